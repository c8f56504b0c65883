# v17 (NOTES): S2 sparse from scratch with the penalty curriculum in one command, one piece
# per call (a second call on the same warm machine resumes with the buffer); evaluated
# once the run has trained its 40 epochs.    SEED=0 TL=540 bash benchmarks/jobs/curriculum.sh
# WHEN=25@0.8 stages it after the first epoch from 25 on that tests at 80% or more
# (run dir ...-gated-sSEED), instead of after epoch 25. The default physics: 0.005 s x 8
# with the 12-contact cap (since NOTES v43; v17 ran on 0.008 s x 5). PHYSICS=xml lifts the
# cap (the scene file as written; run dir ...-xml).
source benchmarks/jobs/common.sh
SEED=${SEED:-0}
TL=${TL:-540}
WHEN=${WHEN:-25}
EPOCHS=${EPOCHS:-40}
case $WHEN in *@*) R=runs/s2-curriculum-gated-s$SEED ;; *) R=runs/s2-curriculum-fresh-s$SEED ;; esac
R=$R$PHYS_SUFFIX
piece "$R" "$(basename "$R")" "$TL" --scenario s2 --seed "$SEED" --epochs "$EPOCHS" \
  --curriculum "$WHEN:collision-penalty=3,obstacle-clearance=0.03" --keep-checkpoints 1 \
  "${PHYS[@]}"
finished "$R" && evaluate "$R" "$(basename "$R")-eval"
pack "$R"
