#!/usr/bin/env python3
"""How many interior-point iterations wheelopt's single-start solve takes on random scenarios.

The scenarios come from `casadi_unseen.py`'s generator (random start/goal pairs, robots, N and
weights). Each runs once with `solver.starts` 1; the script prints the total iteration count, how
many ended `optimal`, the summed solve time, and the averages per weighting and N. Iteration
counts are deterministic, so two builds can be compared exactly (solve times only roughly). Used to
tune the solver's constants; not used by the tests.

    python3 -m venv /tmp/cas && /tmp/cas/bin/pip install casadi numpy   # the generator's imports
    cargo build --release
    /tmp/cas/bin/python bench/iterations.py [--scenarios 200] [--seed 11]
"""
import argparse
import collections
import json
import pathlib
import random
import subprocess

import casadi_unseen as cu

ROOT = pathlib.Path(__file__).resolve().parent.parent


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", type=int, default=200)
    ap.add_argument("--seed", type=int, default=11)
    ap.add_argument("--wheelopt", default=str(ROOT / "target/release/wheelopt"))
    args = ap.parse_args()
    rng = random.Random(args.seed)
    total = optimal = 0
    ms = 0.0
    by = collections.defaultdict(lambda: [0, 0])
    for _ in range(args.scenarios):
        req = cu.scenario(rng)
        req["solver"] = {"starts": 1}
        out = subprocess.run([args.wheelopt, "solve", "-"], input=json.dumps(req),
                             capture_output=True, text=True, check=True).stdout
        plan = json.loads(out)
        it = plan["solver"]["starts"]["total_iterations"]
        total += it
        optimal += plan["status"] == "optimal"
        ms += plan["solver"]["solve_time_ms"]
        key = (req["weights"]["energy"], req["weights"]["time"], req["steps"])
        by[key][0] += 1
        by[key][1] += it
    print(f"{'alpha':>5} {'beta':>5} {'N':>3} {'count':>5} {'mean iterations':>15}")
    for (a, b, n), (count, its) in sorted(by.items()):
        print(f"{a:>5} {b:>5} {n:>3} {count:>5} {its / count:>15.1f}")
    print(f"scenarios {args.scenarios}: {total} iterations, {optimal} optimal, "
          f"{ms:.0f} ms of solving")


if __name__ == "__main__":
    main()
