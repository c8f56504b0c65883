# v47 (NOTES): S2 sparse's headline row over seeds 0-2, the gated curriculum
# (curriculum.sh's defaults), each seed on $EPISODES episodes and one eval.py --reuse
# table with their mean ± sd. A seed whose run is not on this disk (no kept checkpoint in
# $RUNS/s2-curriculum-gated-sS, and no such folder) is copied from its committed run
# (benchmarks/trained/s2-curriculum-gated-2048envs, -s1, ...) when there is one; a seed
# with neither is left out, and the job says so. Each seed's run is evaluated at its last
# checkpoint, and the job prints that epoch and whether the run has all its epochs: the
# committed seed 1 stopped at epoch 20 of a 35-epoch spec, after a resume with an empty
# buffer (RESULTS), so the row is not of one protocol until it is retrained. Each
# eval.json that already holds its last checkpoint on as many episodes is reused.
# Train a seed first with SEED=S bash benchmarks/jobs/curriculum.sh.
#   bash benchmarks/jobs/gated_seeds.sh           (RUNS=folder of the runs [runs])
source benchmarks/jobs/common.sh
RUNS=${RUNS:-runs}
SEEDS=${SEEDS:-0 1 2}
# One line a seed: SEED WHERE EPOCH ALL, WHERE "disk", "committed" (its run folder
# there) or "none"; EPOCH its newest kept checkpoint; ALL 1 when it has the spec's epochs.
# (One python3 for every seed: the checkpoint index costs an orbax import.)
scan() {
  python3 - "$RUNS" "$@" <<'PY'
import sys
from pathlib import Path
from ddpg_jax import run, trained
runs = Path(sys.argv[1])
for seed in sys.argv[2:]:
    committed = "benchmarks/trained/s2-curriculum-gated-2048envs" + ("" if seed == "0" else f"-s{seed}")
    for where, folder in (("disk", runs / f"s2-curriculum-gated-s{seed}"), ("committed", Path(committed))):
        try:
            epoch = run.checkpoint_epoch(folder)
        except (run.RunError, FileNotFoundError, OSError):
            continue
        print(seed, where, epoch, int(epoch == trained.read_run_spec(folder)[1].epochs), folder)
        break
    else:
        print(seed, "none", "-", "-", committed)
PY
}
args=()
while read -r s where epoch all from; do
  R=$RUNS/s2-curriculum-gated-s$s
  case $where in
    none)
      echo "seed $s: no checkpoint in $R and none committed in $from: left out"
      continue ;;
    committed)
      if [ -e "$R" ]; then  # never replace what is there, even a run without a checkpoint
        echo "seed $s: $R holds no checkpoint; move it away to use $from: left out"
        continue
      fi
      mkdir -p "$RUNS" && cp -r "$from" "$R" && echo "seed $s: copied from $from" ;;
  esac
  [ "$all" = 1 ] && how="all its epochs" || how="not all its epochs"
  echo "seed $s: $R at epoch $epoch ($how)"
  args+=(--run "$R")
done < <(scan $SEEDS)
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
