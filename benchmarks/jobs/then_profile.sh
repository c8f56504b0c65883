# A job, then the epoch profile in what is left of the command's budget (one start, two
# measurements; the machine goes back 30 s after a call, so a second call often starts a
# fresh one).   BUDGET=570 bash benchmarks/jobs/then_profile.sh benchmarks/jobs/curriculum_from_c1.sh
source benchmarks/jobs/common.sh
BUDGET=${BUDGET:-570}
MIN_PT=${MIN_PT:-90}
[ $# -ge 1 ] && [ -f "$1" ] || { echo "usage: then_profile.sh JOB_SCRIPT (got: ${1:-nothing})" >&2; exit 2; }
start=$SECONDS
bash "$1"
job_rc=$?
left=$((BUDGET - (SECONDS - start)))
if [ "$left" -ge "$MIN_PT" ]; then
  PT=$left bash benchmarks/jobs/epoch_profile.sh
else
  echo "the job took $((SECONDS - start)) s of BUDGET=$BUDGET: no profile (it needs MIN_PT=$MIN_PT s)"
fi
exit "$job_rc"
