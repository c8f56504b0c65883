# Issue 5's reproduction: Table I's four cases with the paper preset at 250 envs (10 cycles
# of 250 episodes an epoch, 20 epochs = the paper's 5e4 episodes), four processes sharing
# the card, one piece of TL seconds per call; each run is evaluated once it has finished.
#   TL=480 bash benchmarks/jobs/paper_preset.sh
source benchmarks/jobs/common.sh
TL=${TL:-480}
for s in s1 s2; do
  for r in sparse dense; do
    XLA_PYTHON_CLIENT_MEM_FRACTION=0.2 piece "runs/paper-$s-$r" "paper-$s-$r" "$TL" \
      --scenario "$s" --reward "$r" --preset paper --num-envs 250 --n-cycles 10 \
      --keep-checkpoints 1 >/dev/null &
  done
done
wait
for s in s1 s2; do
  for r in sparse dense; do
    R=runs/paper-$s-$r
    echo "== $R"; tail -n 3 "$OUT/paper-$s-$r.log"
    if finished "$R"; then evaluate "$R" "paper-$s-$r-eval"; fi
    pack "$R"
  done
done
bundle_logs paper-preset-logs
