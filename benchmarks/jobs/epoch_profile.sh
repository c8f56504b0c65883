# The training epoch's profile (rollout, physics, updates, buffer) for S2 at 2048 envs, float32,
# under a timeout: each term is written as it lands.   PT=240 bash benchmarks/jobs/epoch_profile.sh
source benchmarks/jobs/common.sh
PT=${PT:-240}
DTYPE=${DTYPE:-float32}
timeout "$PT" python3 benchmarks/epoch_profile.py --scenario s2 --num-envs 2048 --n-batches 2000 \
  --n-cycles 1 --repeats 2 --compute-dtype "$DTYPE" --out "$OUT/profile_$DTYPE.json" \
  >"$OUT/profile_$DTYPE.log" 2>&1
tail -n 30 "$OUT/profile_$DTYPE.log"
