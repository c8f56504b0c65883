# The training epoch's profile (rollout, physics, updates, buffer) for S2 at 2048 envs, float32,
# under a timeout: each term is written as it lands.   PT=240 bash benchmarks/jobs/epoch_profile.sh
# RESUME=PARTIAL.json measures only the terms that an earlier, cut-short profile of the same
# shape and card lacks; on another card (refused) it measures a fresh one in the time left:
#   RESUME=benchmarks/logs/2026-12-21-epoch-profile-s2-2048-float32-h100.json TIMESTEP=0.008 \
#     PT=200 bash ...        (that profile's physics: 0.008 s x 5, the default of then)
# TIMESTEP=T profiles on that timestep instead of the default physics' (the scene file's).
source benchmarks/jobs/common.sh
PT=${PT:-240}
DTYPE=${DTYPE:-float32}
RESUME=${RESUME:-}
TIMESTEP=${TIMESTEP:-}
json="$OUT/profile_$DTYPE.json" log="$OUT/profile_$DTYPE.log"
: >"$log"  # the fallback below reads this call's log only
start=$SECONDS
profile() {
  timeout "$1" python3 benchmarks/epoch_profile.py --scenario s2 --num-envs 2048 --n-batches 2000 \
    --n-cycles 1 --repeats 2 --compute-dtype "$DTYPE" ${TIMESTEP:+--timestep "$TIMESTEP"} \
    --out "$json" "${@:2}" >>"$log" 2>&1
}
if [ -n "$RESUME" ]; then
  cp "$RESUME" "$json" || exit 2
  profile "$PT" --resume "$json"
  if grep -q "another shape or card" "$log"; then
    echo "the partial profile is another card's: a fresh one in the $((PT - (SECONDS - start))) s left" >>"$log"
    rm -f "$json"
    profile "$((PT - (SECONDS - start)))"
  fi
else
  profile "$PT"
fi
tail -n 30 "$log"
