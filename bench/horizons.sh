#!/usr/bin/env bash
# Example 1 (α = β = 20) at growing horizons: the default objective and solve time, and the
# iterations of one start. Prints the rows of the table in docs/benchmarks.md. With --examples,
# the rows of its second table: one start's iterations and objective on each example at N = 40,
# 1000 and 2000.
set -euo pipefail
cd "$(dirname "$0")/.."
if [[ "${1:-}" == "--examples" ]]; then
  for f in example1-time-energy example1-energy example1-time example2-case1 example2-case2 \
    example2-case3 example3-base; do
    row="| $f"
    for n in 40 1000 2000; do
      req=$(jq -c ". + {steps: $n, solver: {starts: 1}}" "examples/$f.json")
      row+=$(./target/release/wheelopt solve - <<<"$req" |
        jq -r '" | \(.solver.iterations) (\(.objective*1000|round/1000))"')
    done
    echo "$row |"
  done
  exit 0
fi
for n in 40 80 200 500 1000 2000; do
  req=$(jq -c ". + {steps: $n}" examples/example1-time-energy.json)
  one=$(jq -c '. + {solver: {starts: 1}}' <<<"$req")
  d=$(./target/release/wheelopt solve - <<<"$req" | jq -r '"\(.objective*1000|round/1000) | \(.solver.solve_time_ms*10|round/10)"')
  o=$(./target/release/wheelopt solve - <<<"$one" | jq -r '"\(.solver.iterations)"')
  echo "| $n | $d | $o |"
done
