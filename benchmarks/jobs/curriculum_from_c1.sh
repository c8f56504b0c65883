# v15 (NOTES): a committed C = 1 S2 run (default: seed 0's, epoch 25) trained on with
# C = 3 and a 3 cm clearance, then evaluated.   R=s2-curriculum-s0 TL=300 bash benchmarks/jobs/curriculum_from_c1.sh
# Seed 1: SRC=benchmarks/trained/s2-sparse-penalty1-2048envs-s1 R=s2-curriculum-s1 TL=300 bash ...
source benchmarks/jobs/common.sh
R=${R:-s2-curriculum-s0}
TL=${TL:-300}
SRC=${SRC:-benchmarks/trained/s2-sparse-penalty1-2048envs}
[ -d "$SRC/checkpoints" ] || { echo "SRC=$SRC: no run with a checkpoint there" >&2; exit 2; }
rm -rf "runs/$R" && cp -r "$SRC" "runs/$R" && rm -f "runs/$R"/eval*.json
python3 train.py --resume "runs/$R" --collision-penalty 3 --obstacle-clearance 0.03 --epochs 40 \
  --time-limit "$TL" --keep-checkpoints 1 --jax-cache-dir "$CACHE" >"$OUT/$R.log" 2>&1
tail -n 6 "$OUT/$R.log"
evaluate "runs/$R" "$R-eval"
pack "runs/$R"
