# v22 (NOTES): S seeds in one vmapped program against one.   SEEDS="1 3" ST=240 bash benchmarks/jobs/seeds_throughput.sh
source benchmarks/jobs/common.sh
SEEDS=${SEEDS:-1 3}
ST=${ST:-240}
# shellcheck disable=SC2086
timeout "$ST" python3 benchmarks/seeds_throughput.py --scenario s2 --num-envs 2048 --n-batches 2000 \
  --n-cycles 1 --seeds $SEEDS --out "$OUT/seeds.json" >"$OUT/seeds.log" 2>&1
tail -n 20 "$OUT/seeds.log"
