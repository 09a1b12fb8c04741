#!/usr/bin/env bash
# Example 1 (α = β = 20) at growing horizons: the default objective and solve time, and the
# iterations of one start. Prints the rows of the table in docs/benchmarks.md.
set -euo pipefail
cd "$(dirname "$0")/.."
for n in 40 80 200 500 1000 2000; do
  req=$(jq -c ". + {steps: $n}" examples/example1-time-energy.json)
  one=$(jq -c '. + {solver: {starts: 1}}' <<<"$req")
  d=$(./target/release/wheelopt solve - <<<"$req" | jq -r '"\(.objective*1000|round/1000) | \(.solver.solve_time_ms*10|round/10)"')
  o=$(./target/release/wheelopt solve - <<<"$one" | jq -r '"\(.solver.iterations)"')
  echo "| $n | $d | $o |"
done
