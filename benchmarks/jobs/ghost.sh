# v39 (NOTES): S2 sparse from scratch with the obstacle a ghost (S1's task on S2's
# observation) until the first epoch from 3 on that tests at 90%, then solid with
# collision penalty 3 on the 3 cm spawn; evaluated once the run has its epochs, or
# (EVAL=1) after any piece in which the obstacle has turned solid.
#   SEED=0 TL=480 bash benchmarks/jobs/ghost.sh
# The default physics: 0.005 s x 8 with the 12-contact cap (since NOTES v43; v39 ran on
# 0.008 s x 5). PHYSICS=xml lifts the cap (the scene file as written; run dir ...-xml).
source benchmarks/jobs/common.sh
SEED=${SEED:-0}
TL=${TL:-480}
WHEN=${WHEN:-3@0.9}
EPOCHS=${EPOCHS:-25}
R=runs/s2-ghost-s$SEED$PHYS_SUFFIX
piece "$R" "$(basename "$R")" "$TL" --scenario s2 --seed "$SEED" --epochs "$EPOCHS" \
  --obstacle-ghost --curriculum "$WHEN:obstacle-ghost=false,collision-penalty=3" \
  --keep-checkpoints 1 "${PHYS[@]}"
solid() {
  python3 -c "import json, sys; c = json.load(open(sys.argv[1] + '/config.json')); \
sys.exit(c['spec']['stages_begun'] < 1)" "$1" 2>/dev/null
}
if finished "$R" || { [ "${EVAL:-0}" = 1 ] && solid "$R"; }; then
  evaluate "$R" "$(basename "$R")-eval"
fi
pack "$R"
