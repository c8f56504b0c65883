# v40 (NOTES): does the then default physics (0.008 s x 5, 12 contacts) slow the lift? Runs
# side by side on one card, EPOCHS each (the per-epoch curves are the measure, not the clock):
# S1 sparse on that physics, and the S2 ghost on the scene file's physics; with SPLIT=1
# also S1 on each half of it (the timestep; the contact cap, today's default: v43).
#   TL=480 bash benchmarks/jobs/physics_lift.sh      (SPLIT=1: four runs)
# v42: S2=1 runs instead (SPLIT is then ignored) the real S2 task (the default collision penalty, C = 1) on the
# scene file's physics, seeds 0 and 1, beside the 0.008 s x 5 runs stored for both.
source benchmarks/jobs/common.sh
TL=${TL:-480}
EPOCHS=${EPOCHS:-8}
declare -A CASES=(
  [s1-dt0.008x5-contacts12]="--scenario s1 --timestep 0.008 --max-contact-points 12"
  [s2-ghost-xml-physics]="--scenario s2 --obstacle-ghost ${XML_PHYSICS[*]}"
)
if [ "${SPLIT:-0}" = 1 ]; then
  CASES[s1-dt0.008-all-contacts]="--scenario s1 --timestep 0.008 --max-contact-points none"
  CASES[s1-xml-dt-contacts12]="--scenario s1 --timestep none --max-contact-points 12"
fi
if [ "${S2:-0}" = 1 ]; then
  CASES=(
    [s2-c1-xml-physics-s0]="--scenario s2 --seed 0 ${XML_PHYSICS[*]}"
    [s2-c1-xml-physics-s1]="--scenario s2 --seed 1 ${XML_PHYSICS[*]}"
  )
fi
FRACTION=$(card_share ${#CASES[@]})
for name in "${!CASES[@]}"; do
  # shellcheck disable=SC2086
  XLA_PYTHON_CLIENT_MEM_FRACTION=$FRACTION piece "runs/$name" "$name" "$TL" ${CASES[$name]} \
    --epochs "$EPOCHS" --keep-checkpoints 1 >/dev/null &
done
wait
for name in "${!CASES[@]}"; do
  echo "== $name"
  grep -E "^epoch" "$OUT/$name.log" | cut -c1-100
  cp "runs/$name/metrics.csv" "$OUT/$name-metrics.csv" 2>/dev/null
done
