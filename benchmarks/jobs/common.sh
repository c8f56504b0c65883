# Helpers for the GPU job scripts in this folder; source it from the repository root.
# Each job writes its logs, and a copy of each run's small files, under $OUT
# (default runs/out); the JAX compilation cache lives in $CACHE (default runs/jax-cache).
set -uo pipefail
OUT=${OUT:-runs/out}
CACHE=${CACHE:-runs/jax-cache}
EPISODES=${EPISODES:-100000}
mkdir -p "$OUT" runs

# piece RUN_DIR LOG SECONDS ARGS...: train RUN_DIR for SECONDS (compile included):
# a fresh run with ARGS, or a --resume of it when it already has a checkpoint.
# The buffer is stored at the stop, so a later piece on the same disk resumes exactly.
piece() {
  local run=$1 log=$2 seconds=$3
  shift 3
  local how=(--run-dir "$run" "$@")
  [ -d "$run/checkpoints" ] && how=(--resume "$run")
  python3 train.py "${how[@]}" --time-limit "$seconds" --save-buffer-at-stop \
    --jax-cache-dir "$CACHE" >>"$OUT/$log.log" 2>&1
  local rc=$?
  tail -n 4 "$OUT/$log.log"
  return $rc
}

# finished RUN_DIR: true when the run's last piece trained its final epoch.
finished() {
  python3 -c "import json,sys; from ddpg_jax import run; d=sys.argv[1]; \
spec=run.RunSpec.from_dict(json.load(open(d+'/config.json'))['spec']); \
sys.exit(run.checkpoint_epoch(d) != spec.epochs)" "$1" 2>/dev/null
}

# evaluate RUN_DIR LOG [eval.py flags]: $EPISODES test episodes with the paper's table.
evaluate() {
  local run=$1 log=$2
  shift 2
  python3 eval.py --run "$run" --episodes "$EPISODES" --chunk 25000 --compare-paper "$@" \
    >"$OUT/$log.log" 2>&1
  tail -n 14 "$OUT/$log.log"
}

# pack RUN_DIR: config, metrics, evaluations and checkpoints (no replay buffer) under $OUT/trained.
pack() {
  local run=$1 dest
  dest="$OUT/trained/$(basename "$1")"
  mkdir -p "$dest"
  cp "$run"/config.json "$run"/metrics.csv "$dest"/ 2>/dev/null
  cp "$run"/eval*.json "$dest"/ 2>/dev/null
  cp -r "$run"/checkpoints "$dest"/ 2>/dev/null
  find "$dest"/checkpoints -mindepth 2 -maxdepth 2 -name '*replay*' -exec rm -rf {} + 2>/dev/null
  du -sh "$dest"
}
