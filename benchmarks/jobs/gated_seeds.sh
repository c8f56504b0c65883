# v47 (NOTES): S2 sparse's headline row over seeds 0-2, the gated curriculum
# (curriculum.sh's defaults), each seed on $EPISODES episodes and one eval.py --reuse
# table with their mean ± sd. A seed whose run is not on this disk is copied from its
# committed run (benchmarks/trained/s2-curriculum-gated-2048envs, -s1, ...) when there is
# one; a seed with neither is left out, and the job says so. Each run's eval.json that
# already holds its last checkpoint on as many episodes is reused, not evaluated again.
# Train a seed first with SEED=S bash benchmarks/jobs/curriculum.sh.
#   bash benchmarks/jobs/gated_seeds.sh           (RUNS=folder of the runs [runs])
source benchmarks/jobs/common.sh
RUNS=${RUNS:-runs}
SEEDS=${SEEDS:-0 1 2}
args=()
for s in $SEEDS; do
  R=$RUNS/s2-curriculum-gated-s$s
  C=benchmarks/trained/s2-curriculum-gated-2048envs
  [ "$s" = 0 ] || C=$C-s$s
  if [ ! -d "$R/checkpoints" ] && [ -d "$C/checkpoints" ]; then
    mkdir -p "$RUNS" && rm -rf "$R" && cp -r "$C" "$R" && echo "seed $s: copied from $C"
  fi
  if [ -d "$R/checkpoints" ]; then
    args+=(--run "$R")
  else
    echo "seed $s: no run in $R and none committed in $C: left out"
  fi
done
[ ${#args[@]} -gt 0 ] || { echo "no seed to evaluate"; exit 1; }
python3 eval.py --reuse "${args[@]}" --episodes "$EPISODES" --chunk 25000 --compare-paper \
  >"$OUT/gated-seeds-eval.log" 2>&1
rc=$?
tail -n 12 "$OUT/gated-seeds-eval.log"
for s in $SEEDS; do
  [ -f "$RUNS/s2-curriculum-gated-s$s/eval.json" ] &&
    cp "$RUNS/s2-curriculum-gated-s$s/eval.json" "$OUT/s2-curriculum-gated-s$s-eval.json"
done
exit $rc
