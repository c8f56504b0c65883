# One run of the default preset and physics: SCENARIO (s1, s2) with REWARD (sparse, dense),
# EPOCHS epochs, seed SEED, in pieces of TL seconds (a second call on the same warm machine
# resumes with the buffer), evaluated on $EPISODES episodes once the run has its EPOCHS, and
# packed. REACH, when set, adds the reach term --c-reach REACH (not in the paper); PENALTY,
# when set, S2's collision penalty --collision-penalty PENALTY (the default preset's is 1).
# The run folder is RUN [runs/SCENARIO-REWARD-default-sSEED, with -reachREACH and
# -penaltyPENALTY when set].
#   SCENARIO=s1 REWARD=dense bash benchmarks/jobs/default_preset.sh   (Table I's dense rows)
#   SCENARIO=s1 REWARD=dense REACH=1 bash benchmarks/jobs/default_preset.sh   (NOTES v53)
#   SCENARIO=s2 REWARD=dense REACH=1 PENALTY=3 bash benchmarks/jobs/default_preset.sh
# KEEP [1] checkpoints are kept, the last KEEP epochs'; with KEEP > 1 the best of them by
# test success (best_kept) is evaluated too, into eval-epochN.json, when it is not the last.
# s1_default.sh is this job for S1 sparse, 10 epochs.
source benchmarks/jobs/common.sh
SCENARIO=${SCENARIO:-s1}
REWARD=${REWARD:-sparse}
SEED=${SEED:-0}
TL=${TL:-450}
EPOCHS=${EPOCHS:-15}
KEEP=${KEEP:-1}
case $SCENARIO in
  s1 | s2) ;;
  *) echo "unknown SCENARIO '$SCENARIO' (s1 or s2)" >&2; exit 2 ;;
esac
case $REWARD in
  sparse | dense) ;;
  *) echo "unknown REWARD '$REWARD' (sparse or dense)" >&2; exit 2 ;;
esac
if [ -n "${PENALTY:-}" ] && [ "$SCENARIO" != s2 ]; then
  echo "PENALTY applies to SCENARIO=s2 only (S1 has no obstacle)" >&2
  exit 2
fi
SHAPING=()
SUFFIX=
if [ -n "${REACH:-}" ]; then
  SHAPING+=(--c-reach "$REACH")
  SUFFIX=-reach$REACH
fi
if [ -n "${PENALTY:-}" ]; then
  SHAPING+=(--collision-penalty "$PENALTY")
  SUFFIX=$SUFFIX-penalty$PENALTY
fi
R=${RUN:-runs/$SCENARIO-$REWARD-default-s$SEED$SUFFIX}
piece "$R" "$(basename "$R")" "$TL" --scenario "$SCENARIO" --reward "$REWARD" --seed "$SEED" \
  --epochs "$EPOCHS" "${SHAPING[@]}" --keep-checkpoints "$KEEP"
best=
if finished "$R"; then
  rm -f "$R"/eval-epoch*.json # an earlier call's best, which may not be today's
  if [ "$KEEP" -gt 1 ]; then
    best=$(best_kept "$R") || best=
    if [ -n "$best" ] && [ "$best" != "$(kept "$R" | tail -n 1)" ]; then
      evaluate "$R" "$(basename "$R")-eval-epoch$best" --epoch "$best" &&
        cp "$R/eval.json" "$R/eval-epoch$best.json" || best=
    else
      best=
    fi
  fi
  evaluate "$R" "$(basename "$R")-eval"
fi
pack "$R" $best
