#!/usr/bin/env python3
"""wheelopt's default solve against CasADi's best start on scenarios nobody tuned for.

Random start/goal pairs (within ±10 m, any headings), random robots (each preset parameter scaled
by a factor in [0.5, 2]), random N in {20, 40, 80} and weights (α, β) from {(20, 20), (20, 0),
(0, 20), (5, 15), (15, 5)}, drawn from a fixed seed. For each scenario CasADi 3.8 + IPOPT and
+ FATROP run the same NLP (multiple shooting, exact Hessian, tolerance 1e-9) from their six
initial guesses each (`casadi_compare.py`), and the best converged objective of those twelve
starts is the reference. wheelopt runs once with its defaults (`wheelopt solve`). Prints one row
per scenario and a summary: how often wheelopt is within 0.1% of the reference or better.

    python3 -m venv /tmp/cas && /tmp/cas/bin/pip install casadi numpy
    cargo build --release
    /tmp/cas/bin/python bench/casadi_unseen.py [--scenarios 30] [--seed 7]

Not used by the tests.
"""
import argparse
import json
import math
import pathlib
import random
import subprocess

import casadi_compare as cc

ROOT = pathlib.Path(__file__).resolve().parent.parent
WEIGHTS = [(20, 20), (20, 0), (0, 20), (5, 15), (15, 5)]


def scenario(rng):
    pose = lambda: {"x": rng.uniform(-10, 10), "y": rng.uniform(-10, 10),
                    "heading": rng.uniform(-math.pi, math.pi)}
    start, goal = pose(), pose()
    robot = {k: v * math.exp(rng.uniform(math.log(0.5), math.log(2.0)))
             for k, v in cc.PRESET.items()}
    a, b = rng.choice(WEIGHTS)
    return {"start": start, "goal": goal, "robot": robot, "steps": rng.choice([20, 40, 80]),
            "weights": {"energy": a, "time": b}}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", type=int, default=30)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--wheelopt", default=str(ROOT / "target/release/wheelopt"))
    ap.add_argument("--starts", type=int, help="solver.starts for wheelopt (default: its own)")
    args = ap.parse_args()
    rng = random.Random(args.seed)
    within = better = worse = no_ref = 0
    print(f"{'#':>3} {'N':>3} {'alpha':>5} {'beta':>5} | {'wheelopt z':>11} {'status':>8} {'ms':>7} | "
          f"{'CasADi best z':>13} {'conv':>5} | {'ratio':>8}")
    for i in range(args.scenarios):
        req = scenario(rng)
        ours_req = dict(req, solver={"starts": args.starts}) if args.starts else req
        out = subprocess.run([args.wheelopt, "solve", "-"], input=json.dumps(ours_req),
                             capture_output=True, text=True, check=True).stdout
        ours = json.loads(out)
        spec = cc.spec_of(req)
        runs = [cc.run_casadi(spec, s, 1) for s in ("ipopt", "fatrop")]
        conv = sum(r["converged"] for r in runs)
        refs = [r["obj"] for r in runs if r["converged"]]
        ref = min(refs) if refs else float("nan")
        z = ours["objective"] if ours["status"] == "optimal" else float("nan")
        ratio = z / ref if refs and ours["status"] == "optimal" else float("nan")
        if not refs:
            no_ref += 1
        elif ratio <= 1.001:
            within += 1
            better += ratio < 1 - 1e-6
        else:
            worse += 1
        w = req["weights"]
        print(f"{i:>3} {req['steps']:>3} {w['energy']:>5} {w['time']:>5} | {z:>11.4f} "
              f"{ours['status']:>8} {ours['solver']['solve_time_ms']:>7.2f} | {ref:>13.4f} "
              f"{conv:>2}/12 | {ratio:>8.5f}", flush=True)
    print(f"within 0.1% of CasADi's best or better: {within} (strictly better: {better}); "
          f"worse: {worse}; no CasADi start converged: {no_ref}")


if __name__ == "__main__":
    main()
