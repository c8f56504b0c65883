# One run of the default preset and physics: SCENARIO (s1, s2) with REWARD (sparse, dense),
# EPOCHS epochs, seed SEED, in pieces of TL seconds (a second call on the same warm machine
# resumes with the buffer), evaluated on $EPISODES episodes once the run has its EPOCHS, and
# packed. REACH, when set, adds the reach term --c-reach REACH (not in the paper). The
# run folder is RUN [runs/SCENARIO-REWARD-default-sSEED, with -reachREACH when set].
#   SCENARIO=s1 REWARD=dense bash benchmarks/jobs/default_preset.sh   (Table I's dense rows)
#   SCENARIO=s1 REWARD=dense REACH=1 bash benchmarks/jobs/default_preset.sh   (NOTES v53)
# s1_default.sh is this job for S1 sparse, 10 epochs.
source benchmarks/jobs/common.sh
SCENARIO=${SCENARIO:-s1}
REWARD=${REWARD:-sparse}
SEED=${SEED:-0}
TL=${TL:-450}
EPOCHS=${EPOCHS:-15}
case $SCENARIO in
  s1 | s2) ;;
  *) echo "unknown SCENARIO '$SCENARIO' (s1 or s2)" >&2; exit 2 ;;
esac
case $REWARD in
  sparse | dense) ;;
  *) echo "unknown REWARD '$REWARD' (sparse or dense)" >&2; exit 2 ;;
esac
REACH_ARGS=()
SUFFIX=
if [ -n "${REACH:-}" ]; then
  REACH_ARGS=(--c-reach "$REACH")
  SUFFIX=-reach$REACH
fi
R=${RUN:-runs/$SCENARIO-$REWARD-default-s$SEED$SUFFIX}
piece "$R" "$(basename "$R")" "$TL" --scenario "$SCENARIO" --reward "$REWARD" --seed "$SEED" \
  --epochs "$EPOCHS" "${REACH_ARGS[@]}" --keep-checkpoints 1
finished "$R" && evaluate "$R" "$(basename "$R")-eval"
pack "$R"
