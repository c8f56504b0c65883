# Issue 5's reproduction: Table I's cases with the paper preset at 250 envs (10 cycles of
# 250 episodes an epoch, 20 epochs = the paper's 5e4 episodes and 5e6 env steps), the
# CASES side by side on one card (the preset's small batches leave it mostly idle), one
# piece of TL seconds per call (repeat on the same disk: each piece resumes the last with
# its buffer). The runs that have trained their 20 epochs are then evaluated on $EPISODES
# episodes, side by side too, and packed.
#   CASES="s2-sparse s1-dense s2-dense" TL=420 bash benchmarks/jobs/paper_preset.sh
# (s1-sparse, the fourth case, trained on the CPU: benchmarks/trained/paper-s1-sparse-250envs-default.)
# A call whose pieces finish runs their evaluations after TL: leave ~120 s for them.
# RUNS: the folder of the runs [runs].
source benchmarks/jobs/common.sh
TL=${TL:-420}
RUNS=${RUNS:-runs}
read -r -a CASES <<<"${CASES:-s1-sparse s1-dense s2-sparse s2-dense}"
for c in "${CASES[@]}"; do
  case $c in
    s1-sparse | s1-dense | s2-sparse | s2-dense) ;;
    *) echo "unknown case $c (one of s1-sparse s1-dense s2-sparse s2-dense)"; exit 2 ;;
  esac
done
FRACTION=$(card_share ${#CASES[@]})
for c in "${CASES[@]}"; do
  XLA_PYTHON_CLIENT_MEM_FRACTION=$FRACTION piece "$RUNS/paper-$c" "paper-$c" "$TL" \
    --scenario "${c%-*}" --reward "${c#*-}" --preset paper --num-envs 250 --n-cycles 10 \
    --keep-checkpoints 1 >/dev/null &
done
wait
for c in "${CASES[@]}"; do
  echo "== $RUNS/paper-$c"; grep -E "^epoch|^done|time limit" "$OUT/paper-$c.log" | tail -n 3 | cut -c1-110
  if finished "$RUNS/paper-$c"; then
    XLA_PYTHON_CLIENT_MEM_FRACTION=$FRACTION evaluate "$RUNS/paper-$c" "paper-$c-eval" >/dev/null &
  fi
done
wait
for c in "${CASES[@]}"; do
  [ -f "$OUT/paper-$c-eval.log" ] && grep -E "^\| paper-$c " "$OUT/paper-$c-eval.log"
  pack "$RUNS/paper-$c"
done
bundle_logs paper-preset-logs
