# S2 sparse from scratch with the penalty curriculum in one command, one piece per call
# (a second call on the same warm machine resumes with the buffer); evaluated on
# $EPISODES episodes once the run has trained its EPOCHS.
#   SEED=0 bash benchmarks/jobs/curriculum.sh     (twice: TL=450 s a piece fits a call of
#   600 s with the pack; the second piece trains the last epochs and evaluates)
# The defaults are the measured recipe (NOTES v46): WHEN=8@0.8 stages collision penalty 3
# after the first epoch from 8 on that tests at 80% or more (run dir ...-gated-sSEED),
# EPOCHS=21. WHEN=25 stages it after epoch 25 whatever the test says, EPOCHS=40 then
# (v17's protocol, on 0.008 s x 5; run dir ...-fresh-sSEED). The default physics:
# 0.005 s x 8 with the 12-contact cap (since NOTES v43). PHYSICS=xml lifts the cap (the
# scene file as written; run dir ...-xml). seeds_row.sh tabulates the gated seeds.
source benchmarks/jobs/common.sh
SEED=${SEED:-0}
TL=${TL:-450}
WHEN=${WHEN:-8@0.8}
case $WHEN in
  *@*) R=runs/s2-curriculum-gated-s$SEED EPOCHS=${EPOCHS:-21} ;;
  *) R=runs/s2-curriculum-fresh-s$SEED EPOCHS=${EPOCHS:-40} ;;
esac
R=$R$PHYS_SUFFIX
piece "$R" "$(basename "$R")" "$TL" --scenario s2 --seed "$SEED" --epochs "$EPOCHS" \
  --curriculum "$WHEN:collision-penalty=3,obstacle-clearance=0.03" --keep-checkpoints 1 \
  "${PHYS[@]}"
finished "$R" && evaluate "$R" "$(basename "$R")-eval"
pack "$R"
