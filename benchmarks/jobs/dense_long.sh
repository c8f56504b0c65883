# Dense on Fetch, the longest piece a call allows (NOTES, fifteenth session's order, item 3):
# S1 dense with 30 checkpoints kept, one piece per call; after the last piece, the last epoch
# and the best test epoch among the kept checkpoints are each evaluated, and both packed.
#   TL=480 bash benchmarks/jobs/dense_long.sh;  TL=480 EVAL=1 bash benchmarks/jobs/dense_long.sh
source benchmarks/jobs/common.sh
TL=${TL:-480}
R=runs/s1-dense-long-s0
piece "$R" s1-dense-long-s0 "$TL" --scenario s1 --reward dense --keep-checkpoints 30
if [ "${EVAL:-0}" = 1 ]; then
  evaluate "$R" s1-dense-long-s0-eval-last
  best=$(best_kept "$R") && evaluate "$R" "s1-dense-long-s0-eval-epoch$best" --epoch "$best"
  pack "$R" "$best"
else
  pack "$R"
fi
