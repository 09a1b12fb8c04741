"""Fleets by prioritised planning: the antipodal swap on a circle and 4 x 4 grids sent to
permutations of their cells, each planned by `wheelopt fleet`; prints one Markdown row per case
(status, least separation, orders tried, wall time, the plans not optimal). Run from the
repository root after `cargo build --release`."""
import json
import math
import random
import subprocess
import sys

WHEELOPT = "./target/release/wheelopt"
# Random permutations of the grid, seeds 1 to SEEDS (seeds 6 and up were not used for tuning).
SEEDS = 12


def swap(n, radius):
    robots = []
    for i in range(n):
        a = 2 * math.pi * i / n
        h = a + math.pi
        robots.append({"id": f"r{i}",
                       "start": {"x": radius * math.cos(a), "y": radius * math.sin(a), "heading": h},
                       "goal": {"x": -radius * math.cos(a), "y": -radius * math.sin(a), "heading": h}})
    return {"robots": robots, "separation": 2.0}


def grid(perm):
    cells = [(3.0 * (i % 4), 3.0 * (i // 4)) for i in range(16)]
    robots = []
    for i, j in enumerate(perm):
        robots.append({"id": f"g{i}", "start": {"x": cells[i][0], "y": cells[i][1], "heading": 0.0},
                       "goal": {"x": cells[j][0], "y": cells[j][1], "heading": 0.0}})
    return {"robots": robots, "separation": 2.0}


def cases():
    yield "8 on a 5 m circle, antipodal swap", swap(8, 5.0)
    yield "16 on a grid, quarter turn", grid([(3 - i // 4) + 4 * (i % 4) for i in range(16)])
    yield "16 on a grid, transposed", grid([(i % 4) * 4 + i // 4 for i in range(16)])
    yield "16 on a grid, reversed", grid([15 - i for i in range(16)])
    for seed in range(1, 1 + SEEDS):
        rng = random.Random(seed)
        perm = list(range(16))
        rng.shuffle(perm)
        yield f"16 on a grid, random permutation (seed {seed})", grid(perm)


def main():
    print("| case | status | optimal plans | min separation (m) | orders | wall time (ms) "
          "| plans not optimal |")
    print("|---|---|---:|---:|---:|---:|---|")
    for name, req in cases():
        out = subprocess.run([WHEELOPT, "fleet", "-"], input=json.dumps(req), text=True,
                             capture_output=True, check=True).stdout
        r = json.loads(out)
        optimal = sum(1 for p in r["plans"] if p and p["status"] == "optimal")
        sep = r["min_separation"]
        # The robots of the last order whose plans are not optimal: status and iterations.
        failed = ", ".join(
            f"{robot['id']} {p['status']} ({p['solver']['iterations']} it.)"
            for robot, p in zip(req["robots"], r["plans"])
            if p and p["status"] != "optimal") or "none"
        print(f"| {name} | {r['status']} | {optimal} of {len(r['plans'])} | "
              f"{sep:.4f} | {r['attempts']} | {r['wall_time_ms']:.0f} | {failed} |")
        sys.stdout.flush()


if __name__ == "__main__":
    main()
