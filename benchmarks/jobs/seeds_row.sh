# One recipe's row over seeds 0-2 (v47, v50 in NOTES): each seed on $EPISODES episodes and
# one eval.py --reuse table with their mean ± sd. RECIPE picks the runs:
#   s2-gated (default)  S2 sparse, the gated curriculum (curriculum.sh's defaults): the runs
#                       $RUNS/s2-curriculum-gated-sS, committed as
#                       benchmarks/trained/s2-curriculum-gated-2048envs, -s1, -s2
#   s1                  S1 sparse, the default preset and physics, 10 epochs (s1_default.sh):
#                       $RUNS/s1-default-sS, committed as
#                       benchmarks/trained/s1-sparse-2048envs-default, -s1, -s2
# A seed whose run is not on this disk (no kept checkpoint in its folder, and no such
# folder) is copied from its committed run when there is one; a seed with neither is left
# out, and the job says so. Each seed's run is evaluated at its last checkpoint, and the
# job prints that epoch and whether the run has all its epochs (the committed S2 seed 1
# stopped at epoch 20 of a 35-epoch spec after a resume with an empty buffer: RESULTS).
# Each eval.json that already holds its last checkpoint on as many episodes is reused.
# Train a seed first with SEED=S bash benchmarks/jobs/curriculum.sh (s2-gated) or
# s1_default.sh (s1).
#   RECIPE=s1 bash benchmarks/jobs/seeds_row.sh   (RUNS=folder of the runs [runs])
source benchmarks/jobs/common.sh
RUNS=${RUNS:-runs}
SEEDS=${SEEDS:-0 1 2}
RECIPE=${RECIPE:-s2-gated}
case $RECIPE in
  s2-gated) RUN=s2-curriculum-gated-s COMMITTED=benchmarks/trained/s2-curriculum-gated-2048envs
    LOG=gated-seeds-eval ;;
  s1) RUN=s1-default-s COMMITTED=benchmarks/trained/s1-sparse-2048envs-default LOG=s1-seeds-eval ;;
  *) echo "unknown RECIPE '$RECIPE' (s2-gated or s1)" >&2; exit 2 ;;
esac
# One line a seed: SEED WHERE EPOCH ALL, WHERE "disk", "committed" (its run folder
# there) or "none"; EPOCH its newest kept checkpoint; ALL 1 when it has the spec's epochs.
# (One python3 for every seed: the checkpoint index costs an orbax import.)
scan() {
  python3 - "$RUNS" "$RUN" "$COMMITTED" "$@" <<'PY'
import sys
from pathlib import Path
from ddpg_jax import run, trained
runs, prefix, committed_prefix = Path(sys.argv[1]), sys.argv[2], sys.argv[3]
for seed in sys.argv[4:]:
    committed = committed_prefix + ("" if seed == "0" else f"-s{seed}")
    for where, folder in (("disk", runs / f"{prefix}{seed}"), ("committed", Path(committed))):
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
  R=$RUNS/$RUN$s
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
  >"$OUT/$LOG.log" 2>&1
rc=$?
tail -n 12 "$OUT/$LOG.log"
for s in $SEEDS; do
  [ -f "$RUNS/$RUN$s/eval.json" ] && cp "$RUNS/$RUN$s/eval.json" "$OUT/$RUN$s-eval.json"
done
exit $rc
