# The training epoch's profile (rollout, physics, updates, buffer) for S2 at 2048 envs, float32,
# under a timeout: each term is written as it lands.   PT=240 bash benchmarks/jobs/epoch_profile.sh
# RESUME=PARTIAL.json measures only the terms that an earlier, cut-short profile of the same
# shape and card lacks (epoch_profile.py refuses another card's):
#   RESUME=benchmarks/logs/2026-12-21-epoch-profile-s2-2048-float32-h100.json PT=200 bash ...
source benchmarks/jobs/common.sh
PT=${PT:-240}
DTYPE=${DTYPE:-float32}
RESUME=${RESUME:-}
resume=()
if [ -n "$RESUME" ]; then
  cp "$RESUME" "$OUT/profile_$DTYPE.json" || exit 2
  resume=(--resume "$OUT/profile_$DTYPE.json")
fi
timeout "$PT" python3 benchmarks/epoch_profile.py --scenario s2 --num-envs 2048 --n-batches 2000 \
  --n-cycles 1 --repeats 2 --compute-dtype "$DTYPE" --out "$OUT/profile_$DTYPE.json" "${resume[@]}" \
  >"$OUT/profile_$DTYPE.log" 2>&1
tail -n 30 "$OUT/profile_$DTYPE.log"
