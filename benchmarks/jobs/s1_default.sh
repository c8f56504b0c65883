# S1 sparse with the default preset and physics, 10 epochs (NOTES v50: 95% came between
# epochs 6 and 10 in three of four runs), in pieces of TL seconds (a second call on the same
# warm machine resumes with the buffer; one piece of 450 s holds the 10 epochs with a cold
# compile on one H100 or H200); evaluated on $EPISODES episodes once the run has its EPOCHS.
#   SEED=0 bash benchmarks/jobs/s1_default.sh; RECIPE=s1 bash benchmarks/jobs/seeds_row.sh
source benchmarks/jobs/common.sh
SEED=${SEED:-0}
TL=${TL:-450}
EPOCHS=${EPOCHS:-10}
R=runs/s1-default-s$SEED
piece "$R" "$(basename "$R")" "$TL" --scenario s1 --seed "$SEED" --epochs "$EPOCHS" \
  --keep-checkpoints 1
finished "$R" && evaluate "$R" "$(basename "$R")-eval"
pack "$R"
