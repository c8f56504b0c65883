# v17 (NOTES): S2 sparse from scratch with the penalty curriculum in one command, one piece
# per call (a second call on the same warm machine resumes with the buffer); evaluated
# once the run has trained its 40 epochs.    SEED=0 TL=540 bash benchmarks/jobs/curriculum.sh
source benchmarks/jobs/common.sh
SEED=${SEED:-0}
TL=${TL:-540}
R=runs/s2-curriculum-fresh-s$SEED
piece "$R" "$(basename "$R")" "$TL" --scenario s2 --seed "$SEED" --epochs 40 \
  --curriculum 25:collision-penalty=3,obstacle-clearance=0.03 --keep-checkpoints 1
finished "$R" && evaluate "$R" "$(basename "$R")-eval"
pack "$R"
