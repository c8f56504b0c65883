# The S2 gated curriculum's row over seeds 0-2: seeds_row.sh with its default RECIPE=s2-gated
# (this name is the one RESULTS.md's earlier commands use).
exec bash benchmarks/jobs/seeds_row.sh "$@"
