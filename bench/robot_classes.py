#!/usr/bin/env python3
"""Robots of every size: random robots from TurtleBot size to heavy warehouse AMRs, with CasADi's
best start as the reference.

A robot's size t is drawn uniformly in [0, 1], and each parameter log-uniformly around its value at
that size: body mass 1-500 kg, wheel radius 0.03-0.3 m, half-width 0.08-0.5 m, torque bound
0.05-50 N m. The inertias follow from the masses (a box-shaped body, disc wheels), the centre of
mass sits up to 0.4 b ahead of the axle, and the goal lies 4-40 half-widths away with any
headings. N is drawn from {20, 40, 80}; each robot is solved at five weightings (alpha, beta).

For each scenario CasADi 3.8 + IPOPT and + FATROP solve the service's default NLP (the exact step,
multiple shooting, exact Hessian, tolerance 1e-9, at most 1000 iterations) from six guesses each:
straight-line states with uniform periods sized to the robot (0.6, 1 and 1.6 times an
accelerate-then-brake estimate of the motion, over N), at rest or with wheel speeds of +-0.1 rad/s.
The best converged objective of those twelve starts is the reference; CasADi gets the service's
default bounds, the shortest period included (`least_period`). `--write FILE` computes the
references and stores them with the scenarios (`tests/it/data/robot-classes-seed{2,3}.json` are
read by the test `robots::`); `--compare FILE...` solves each stored scenario with wheelopt's
defaults (with `--starts K`, K starts) and prints one row per scenario and a table by robot mass
and weighting (seed 1 was used for tuning, seeds 2 and 3 were not); `--refresh FILE` recomputes
the references whose default shortest period has changed.

    python3 -m venv /tmp/cas && /tmp/cas/bin/pip install casadi numpy
    cargo build --release
    /tmp/cas/bin/python bench/robot_classes.py --seed 2 --robots 30 --write FILE
    /tmp/cas/bin/python bench/robot_classes.py --compare tests/it/data/robot-classes-seed[23].json
"""
import argparse
import json
import math
import pathlib
import random
import statistics
import subprocess
import sys

import casadi_compare as cc

ROOT = pathlib.Path(__file__).resolve().parent.parent
WEIGHTS = [(20, 20), (20, 0), (0, 20), (5, 15), (15, 5)]
# Iterations each CasADi start may take.
MAX_ITER = 1000
# (smallest, largest) of each size-driven parameter.
RANGES = {"body_mass": (1.0, 500.0), "wheel_radius": (0.03, 0.3), "half_width": (0.08, 0.5),
          "torque": (0.05, 50.0)}


def robot(rng):
    """A robot and its torque bound, every parameter consistent with one size."""
    t = rng.random()
    size = {}
    for name, (lo, hi) in RANGES.items():
        # Log-uniform jitter of a sixth of the range around the size's value, kept in range.
        s = min(1.0, max(0.0, t + rng.uniform(-1 / 6, 1 / 6)))
        size[name] = lo * (hi / lo) ** s
    m, r, b = size["body_mass"], size["wheel_radius"], size["half_width"]
    mw = m * rng.uniform(0.03, 0.1)
    length, width = 2 * b * rng.uniform(0.8, 1.5), 2 * b
    params = {
        "wheel_radius": r, "half_width": b, "mass_offset": b * rng.uniform(0.0, 0.4),
        "body_mass": m, "wheel_mass": mw, "body_inertia": m * (length ** 2 + width ** 2) / 12,
        "wheel_inertia": mw * r * r / 2, "motor_inertia": mw * r * r / 4,
    }
    return params, size["torque"]


def estimate(params, torque, distance, turn):
    """Accelerate-then-brake time over the distance plus the same for the turn (s)."""
    r, b, m11, m12, _ = cc.derived(params)
    a = r * torque / (m11 + m12)
    alpha = r * torque / (b * (m11 - m12))
    return 2 * math.sqrt(distance / a) + 2 * math.sqrt(abs(turn) / alpha)


def least_period(params, torque, steps):
    """The service's default shortest period: 0.01 s (10 s / N past 1000 steps), times the
    robot's time unit T where T < 1 (the time to cover its half-width from rest at full torque,
    over the preset's; at least 0.1)."""
    def crossing(p, tau):
        r, b, m11, m12, _ = cc.derived(p)
        return math.sqrt(b / (r * tau / (m11 + m12)))
    unit = min(1.0, max(0.1, crossing(params, torque) / crossing(cc.PRESET, 1.0)))
    return min(0.01, 10.0 / steps) * unit


def scenarios(seed, robots):
    """`robots` robots of the given seed, each at the five weightings."""
    rng = random.Random(seed)
    out = []
    for _ in range(robots):
        params, torque = robot(rng)
        b = params["half_width"]
        d, bearing = b * rng.uniform(4, 40), rng.uniform(-math.pi, math.pi)
        start = {"x": 0.0, "y": 0.0, "heading": rng.uniform(-math.pi, math.pi)}
        goal = {"x": d * math.cos(bearing), "y": d * math.sin(bearing),
                "heading": rng.uniform(-math.pi, math.pi)}
        steps = rng.choice([20, 40, 80])
        t = estimate(params, torque, d, math.pi)
        for a, be in WEIGHTS:
            out.append({
                "request": {"start": start, "goal": goal, "steps": steps, "robot": params,
                            "torque": {"min": -torque, "max": torque},
                            "weights": {"energy": a, "time": be}},
                "guess_periods": [min(2.0, max(0.01, f * t / steps)) for f in (0.6, 1.0, 1.6)],
            })
    return out


def reference(case):
    req = case["request"]
    spec = cc.spec_of(dict(req, guess_periods=case["guess_periods"]))
    spec["ts"] = (least_period(req["robot"], req["torque"]["max"], req["steps"]), 2.0)
    spec["max_iter"] = MAX_ITER
    runs = [cc.run_casadi(spec, s, 1) for s in ("ipopt", "fatrop")]
    refs = [r["obj"] for r in runs if r["converged"]]
    return (min(refs) if refs else None), sum(r["converged"] for r in runs)


def compare(paths, wheelopt, starts=None):
    """wheelopt's default solve (or one of `starts` starts) of every stored scenario against its
    CasADi reference: one row per scenario, then a Markdown table by robot mass and by weighting."""
    cases = [c for path in paths for c in json.loads(pathlib.Path(path).read_text())["cases"]]
    rows = []
    print(f"{'#':>3} {'N':>3} {'kg':>7} {'a':>3} {'b':>3} | {'wheelopt z':>12} {'status':>9} "
          f"{'it':>5} {'ms':>7} | {'CasADi best':>12} | {'ratio':>8}")
    for i, case in enumerate(cases):
        req, best = case["request"], case["casadi_best"]
        sent = dict(req, solver={"starts": starts}) if starts else req
        ours = json.loads(subprocess.run([wheelopt, "solve", "-"], input=json.dumps(sent),
                                         capture_output=True, text=True, check=True).stdout)
        ok = ours["status"] == "optimal"
        z = ours["objective"] if ok else float("nan")
        ratio = z / best if best and ok else float("nan")
        w, m = req["weights"], req["robot"]["body_mass"]
        rows.append({"ok": ok, "ratio": ratio, "it": ours["solver"]["iterations"],
                     "ms": ours["solver"]["solve_time_ms"],
                     "class": "1-10 kg" if m < 10 else "10-100 kg" if m < 100 else "100-500 kg",
                     "weights": f"{w['energy']}/{w['time']}"})
        print(f"{i:>3} {req['steps']:>3} {m:>7.2f} {w['energy']:>3} {w['time']:>3} | {z:>12.6g} "
              f"{ours['status']:>9} {ours['solver']['iterations']:>5} "
              f"{ours['solver']['solve_time_ms']:>7.2f} | {best or float('nan'):>12.6g} | "
              f"{ratio:>8.5f}", flush=True)
    print("\n| robots | scenarios | within 0.1% | above +0.3% | worst | not optimal | median iterations "
          "| median ms |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    groups = [("all", rows)]
    for key in ("class", "weights"):
        for name in sorted({r[key] for r in rows}, key=lambda n: [float(v) for v in n.replace(" kg", "").replace("-", "/").split("/")]):
            groups.append((name if key == "class" else f"alpha/beta = {name}",
                           [r for r in rows if r[key] == name]))
    for name, g in groups:
        ratios = [r["ratio"] for r in g if r["ok"] and r["ratio"] == r["ratio"]]
        its = sorted(r["it"] for r in g)
        print(f"| {name} | {len(g)} | {sum(q <= 1.001 for q in ratios)} | "
              f"{sum(q > 1.003 for q in ratios)} | {max(ratios):.4f} | "
              f"{sum(not r['ok'] for r in g)} | {statistics.median(its):g} | "
              f"{statistics.median(r['ms'] for r in g):.1f} |")


def refresh(seed, robots, path):
    data = json.loads(pathlib.Path(path).read_text())
    for i, (case, stored) in enumerate(zip(scenarios(seed, robots), data["cases"])):
        req = case["request"]
        tmin = least_period(req["robot"], req["torque"]["max"], req["steps"])
        if stored.get("least_period", 0.01) != tmin:
            stored["casadi_best"], stored["casadi_converged"] = reference(case)
            print(f"{i:>3} T_min={tmin:.5f} best={stored['casadi_best']}", flush=True)
        stored["least_period"] = tmin
        pathlib.Path(path).write_text(json.dumps(data, indent=1) + "\n")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--robots", type=int, default=30)
    ap.add_argument("--write", help="compute the references and store them in this JSON file")
    ap.add_argument("--compare", nargs="+", metavar="FILE",
                    help="compare wheelopt with the references stored in these files")
    ap.add_argument("--refresh", metavar="FILE",
                    help="recompute the references of the stored scenarios whose default "
                         "shortest period differs from the one they were computed with")
    ap.add_argument("--starts", type=int,
                    help="with --compare: solve with this many starts (default: the service's)")
    ap.add_argument("--wheelopt", default=str(ROOT / "target/release/wheelopt"))
    args = ap.parse_args()
    if args.compare:
        return compare(args.compare, args.wheelopt, args.starts)
    if args.refresh:
        return refresh(args.seed, args.robots, args.refresh)
    stored = []
    for i, case in enumerate(scenarios(args.seed, args.robots)):
        best, converged = reference(case)
        req = case["request"]
        stored.append({"request": req, "casadi_best": best, "casadi_converged": converged,
                       "least_period": least_period(req["robot"], req["torque"]["max"],
                                                    req["steps"])})
        print(f"{i:>3} N={req['steps']:>2} m={req['robot']['body_mass']:7.2f} "
              f"best={best} ({converged}/12)", flush=True)
        if args.write:
            about = (f"Scenarios of bench/robot_classes.py --seed {args.seed} --robots "
                     f"{args.robots} with the best objective of CasADi's twelve starts "
                     "(null: none converged).")
            pathlib.Path(args.write).write_text(
                json.dumps({"about": about, "cases": stored}, indent=1) + "\n")


if __name__ == "__main__":
    main()
