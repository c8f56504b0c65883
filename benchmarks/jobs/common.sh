# Helpers for the GPU job scripts in this folder; source it from the repository root.
# Each job writes its logs, and each run packed as one file (pack), under $OUT
# (default runs/out); the JAX compilation cache lives in $CACHE (default runs/jax-cache).
set -uo pipefail
OUT=${OUT:-runs/out}
CACHE=${CACHE:-runs/jax-cache}
EPISODES=${EPISODES:-100000}
mkdir -p "$OUT" runs
# The scene file's physics as written (0.005 s x 8, every contact; the default caps contacts at 12).
XML_PHYSICS=(--timestep none --max-contact-points none)
# PHYSICS=xml: the jobs that take it add $PHYS to train.py and $PHYS_SUFFIX to the run dir.
PHYS=()
PHYS_SUFFIX=
if [ "${PHYSICS:-default}" = xml ]; then
  PHYS=("${XML_PHYSICS[@]}")
  PHYS_SUFFIX=-xml
fi

# card_share N: the XLA_PYTHON_CLIENT_MEM_FRACTION of each of N processes sharing the card
# (0.9 of its memory among them).
card_share() {
  awk "BEGIN { printf \"%.2f\", 0.9 / $1 }"
}

# piece RUN_DIR LOG SECONDS ARGS...: train RUN_DIR for SECONDS (compile included):
# a fresh run with ARGS, or a --resume of it when it already has a checkpoint.
# The buffer is stored at the stop, so a later piece on the same disk resumes exactly.
piece() {
  local run=$1 log=$2 seconds=$3
  shift 3
  local how=(--run-dir "$run" "$@") again=() args=("$@") i
  # A resume trains on the stored configuration, not on ARGS, but for two flags
  # passed again: --keep-checkpoints, which is not stored (else the resume keeps 3),
  # and --epochs, the new total (so EPOCHS=25 on a copy of a 10-epoch run trains to 25).
  for i in "${!args[@]}"; do
    case ${args[$i]} in
      --keep-checkpoints | --epochs) again+=("${args[$i]}" "${args[$((i + 1))]}") ;;
    esac
  done
  [ -d "$run/checkpoints" ] && how=(--resume "$run" "${again[@]}")
  python3 train.py "${how[@]}" --time-limit "$seconds" --save-buffer-at-stop \
    --jax-cache-dir "$CACHE" >>"$OUT/$log.log" 2>&1
  local rc=$?
  tail -n 4 "$OUT/$log.log"
  return $rc
}

# finished RUN_DIR: true when the run's last piece trained its final epoch.
finished() {
  python3 -c "import sys; from pathlib import Path; from ddpg_jax import run, trained; d=Path(sys.argv[1]); \
sys.exit(run.checkpoint_epoch(d) != trained.read_run_spec(d)[1].epochs)" "$1" 2>/dev/null
}

# kept RUN_DIR: the epochs of its kept checkpoints, oldest first, one a line (the
# checkpointer's own list: a half-written checkpoint folder is not one of them).
kept() {
  python3 -c "import sys; from ddpg_jax.checkpoint import kept_epochs_read_only; \
print(*kept_epochs_read_only(sys.argv[1] + '/checkpoints'), sep='\n')" "$1" 2>/dev/null
}

# best_kept RUN_DIR: of its kept checkpoints, the epoch with the highest test success in
# metrics.csv (the newest among equals): a choice made on the training run's own test
# episodes, so its 10^5-episode figure (fresh seeds) is named as the best epoch's.
# Prints nothing, and fails, when no kept epoch has a test success in metrics.csv.
best_kept() {
  # shellcheck disable=SC2046
  python3 -c "import csv, sys; kept = set(sys.argv[2:]); \
rows = [r for r in csv.DictReader(open(sys.argv[1])) if r['epoch'] in kept and r['test/is_success']]; \
print(max(reversed(rows), key=lambda r: float(r['test/is_success']))['epoch'])" \
    "$1/metrics.csv" $(kept "$1") 2>/dev/null
}

# evaluate RUN_DIR LOG [eval.py flags]: $EPISODES test episodes with the paper's table;
# returns eval.py's exit status.
evaluate() {
  local run=$1 log=$2 rc
  shift 2
  python3 eval.py --run "$run" --episodes "$EPISODES" --chunk 25000 --compare-paper "$@" \
    >"$OUT/$log.log" 2>&1
  rc=$?
  tail -n 14 "$OUT/$log.log"
  return $rc
}

# pack RUN_DIR [EPOCH ...]: $OUT/<run name>.tar.gz with the run's config, metrics and
# evaluations and its newest checkpoint (and those of EPOCH ...), without replay buffers:
# one file of ~4 MB a checkpoint, as what comes back from $OUT is a few files of at most
# 16 MiB each, two folders deep.
pack() {
  local run=$1 name parent last members=()
  shift
  name=$(basename "$run")
  parent=$(dirname "$run")
  last=$(kept "$run" | tail -n 1)
  for f in "$run"/config.json "$run"/metrics.csv "$run"/eval*.json; do
    [ -f "$f" ] && members+=("$name/$(basename "$f")")
  done
  for e in $last "$@"; do
    [ -n "$e" ] && [ -d "$run/checkpoints/$e" ] && members+=("$name/checkpoints/$e")
  done
  tar -czf "$OUT/$name.tar.gz" -C "$parent" --exclude="$name/checkpoints/*/replay" "${members[@]}"
  du -h "$OUT/$name.tar.gz"
}

# bundle_logs NAME: the logs under $OUT into one $OUT/NAME.tar.gz (jobs with many logs).
bundle_logs() {
  (cd "$OUT" && tar -czf "$1.tar.gz" --remove-files ./*.log)
}
