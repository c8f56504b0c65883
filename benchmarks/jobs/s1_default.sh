# S1 sparse with the default preset and physics, 10 epochs (NOTES v50 and 2026-12-24: 95%
# came between epochs 6 and 10 in four of five runs), in pieces of TL seconds (a second
# call on the same warm machine resumes with the buffer; one piece of 450 s holds the 10
# epochs with a cold compile on one H100 or H200); evaluated on $EPISODES episodes once the
# run has its EPOCHS.
# default_preset.sh with S1 sparse, into runs/s1-default-sSEED (seeds_row.sh's folders).
#   SEED=0 bash benchmarks/jobs/s1_default.sh; RECIPE=s1 bash benchmarks/jobs/seeds_row.sh
SEED=${SEED:-0}
SCENARIO=s1 REWARD=sparse EPOCHS=${EPOCHS:-10} RUN=runs/s1-default-s$SEED SEED=$SEED \
  bash benchmarks/jobs/default_preset.sh
