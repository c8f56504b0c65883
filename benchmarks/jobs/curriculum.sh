# S2 sparse from scratch with the penalty curriculum in one command, one piece per call
# (a second call on the same warm machine resumes with the buffer); evaluated once the
# run has trained its EPOCHS.    SEED=0 TL=560 bash benchmarks/jobs/curriculum.sh
# The defaults are the measured recipe (NOTES v46): WHEN=8@0.8 stages collision penalty 3
# after the first epoch from 8 on that tests at 80% or more (run dir ...-gated-sSEED),
# EPOCHS=21. WHEN=25 stages it after epoch 25 whatever the test says (v17's protocol, run
# dir ...-fresh-sSEED, on 0.008 s x 5 then). The default physics: 0.005 s x 8 with the
# 12-contact cap (since NOTES v43). PHYSICS=xml lifts the cap (the scene file as written;
# run dir ...-xml). gated_seeds.sh tabulates the seeds.
source benchmarks/jobs/common.sh
SEED=${SEED:-0}
TL=${TL:-560}
WHEN=${WHEN:-8@0.8}
EPOCHS=${EPOCHS:-21}
case $WHEN in *@*) R=runs/s2-curriculum-gated-s$SEED ;; *) R=runs/s2-curriculum-fresh-s$SEED ;; esac
R=$R$PHYS_SUFFIX
piece "$R" "$(basename "$R")" "$TL" --scenario s2 --seed "$SEED" --epochs "$EPOCHS" \
  --curriculum "$WHEN:collision-penalty=3,obstacle-clearance=0.03" --keep-checkpoints 1 \
  "${PHYS[@]}"
finished "$R" && evaluate "$R" "$(basename "$R")-eval"
pack "$R"
