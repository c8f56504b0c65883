# v14 (NOTES): the committed C = 3 S2 run (epoch 32) trained on, then evaluated.
#   TL=420 bash benchmarks/jobs/penalty3_resume.sh
source benchmarks/jobs/common.sh
TL=${TL:-420}
R=runs/s2-sparse-c03-pen3-s0
[ -d "$R" ] || { cp -r benchmarks/trained/s2-sparse-penalty3-2048envs "$R" && rm -f "$R"/eval*.json; }
piece "$R" "$(basename "$R")" "$TL"
evaluate "$R" "$(basename "$R")-eval"
pack "$R"
