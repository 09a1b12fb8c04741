#!/usr/bin/env python3
"""Solve the paper's cases with CasADi + IPOPT and CasADi + FATROP, and compare with wheelopt.

Same NLP as wheelopt (eq. 25 with the README's robot preset and defaults): multiple shooting over the reduced
state (x, y, phi, v_R, v_L), controls (u_R, u_L, T_s), the 2nd-order Taylor model f_D, torque limits
as path constraints, terminal pose as bounds and terminal body velocities within tolerance, exact
Hessian, tolerance 1e-9, objective scaled by 1/max(alpha, beta) as wheelopt does.

Each CasADi solver runs from six initial guesses (straight line between the poses, wheel speeds 0 or
±0.1 rad/s, uniform periods of 0.3, 0.5 or 0.8 s); the median wall time (CasADi's t_wall_total) over
the converged starts is reported, with their median iterations and best objective. wheelopt is
measured by `wheelopt bench` (one start from its default guess, and the default multi-start) right
before and right after each case's CasADi solves, and the mean of the two medians is reported, so
that both sides of a ratio come from the same minutes.

    python3 -m venv /tmp/cas && /tmp/cas/bin/pip install casadi numpy
    cargo build --release
    /tmp/cas/bin/python bench/casadi_compare.py [--repeat 21] [--cpu 1]

On the 2-core development VM, wheelopt's one-start medians on one core and then the other, seconds
apart, differed by up to 1.5x (2026-12-17; core 0 was the slow one in three of six pinned runs,
core 1 in one): `--cpu N` keeps both sides of the one-start ratio on core N, so that at least the
core is the same.

Not used by the tests.
"""
import argparse
import json
import math
import os
import pathlib
import statistics
import subprocess
import sys

import casadi as ca
import numpy

ROOT = pathlib.Path(__file__).resolve().parent.parent
CASES = [
    ("ex1 a=b=20", "example1-time-energy.json"),
    ("ex1 a=20 b=0", "example1-energy.json"),
    ("ex1 a=0 b=20", "example1-time.json"),
    ("ex2 case1", "example2-case1.json"),
    ("ex2 case2", "example2-case2.json"),
    ("ex2 case3", "example2-case3.json"),
    ("ex3 a=b=10", "example3-base.json"),
]

# The README's robot preset.
PRESET = {
    "wheel_radius": 0.15, "half_width": 0.75, "mass_offset": 0.3, "body_mass": 30.0,
    "wheel_mass": 1.0, "body_inertia": 15.625, "wheel_inertia": 0.005, "motor_inertia": 0.0025,
}


def derived(robot):
    """r, b, M11, M12 and the Coriolis coefficient c of a robot (the formulas of src/model/mod.rs)."""
    p = {**PRESET, **(robot or {})}
    r, b, d = p["wheel_radius"], p["half_width"], p["mass_offset"]
    mc, mw = p["body_mass"], p["wheel_mass"]
    m = mc + 2 * mw
    i = mc * d * d + 2 * mw * b * b + p["body_inertia"] + 2 * p["motor_inertia"]
    k = r * r / (4 * b * b)
    return r, b, k * (m * b * b + i) + p["wheel_inertia"], k * (m * b * b - i), r * r * mc * d / (2 * b)


def spec_of(req):
    """The NLP's data from a SolveRequest, with the service's defaults for what it leaves out."""
    bounds = lambda name, lo, hi: (req.get(name, {}).get("min", lo), req.get(name, {}).get("max", hi))
    tol = req.get("tolerances", {})
    w = req.get("weights", {})
    return {
        "steps": req.get("steps", 40),
        "ts": bounds("sampling_period", 0.01, 2.0),
        "torque": bounds("torque", -1.0, 1.0),
        "tol_p": tol.get("position", 1e-3), "tol_h": tol.get("heading", 1e-7),
        "tol_v": tol.get("velocity", 1e-9),
        "start": (req["start"]["x"], req["start"]["y"], req["start"]["heading"]),
        "goal": (req["goal"]["x"], req["goal"]["y"], req["goal"]["heading"]),
        "alpha": w.get("energy", 20.0), "beta": w.get("time", 20.0),
        "robot": req.get("robot", {}),
        "disc": req.get("discretization", {}).get("method", "exact"),
        "guess_periods": req.get("guess_periods", (0.3, 0.5, 0.8)),
    }


def model(robot=None, disc="taylor2"):
    """One step of the robot: the paper's Taylor step, or (`exact`) the closed-form heading and
    speeds with the position by Gauss-Legendre quadrature (2 panels of 8 nodes)."""
    R, B, M11, M12, C = derived(robot)
    x = ca.SX.sym("x", 5)
    u = ca.SX.sym("u", 3)
    phi, vr, vl = x[2], x[3], x[4]
    ur, ul, ts = u[0], u[1], u[2]
    v, w = R * (vr + vl) / 2, R * (vr - vl) / (2 * B)
    vd, wd = R * (ur + ul) / 2, R * (ur - ul) / (2 * B)
    if disc == "exact":
        xi, wt = numpy.polynomial.legendre.leggauss(8)
        panels = 2
        dx = dy = 0
        for p in range(panels):
            for a, c in zip(xi, wt):
                t = ts * (p + (a + 1) / 2) / panels
                psi = phi + w * t + wd * t * t / 2
                vt = v + vd * t
                dx += ts / panels * c / 2 * vt * ca.cos(psi)
                dy += ts / panels * c / 2 * vt * ca.sin(psi)
        px, py = x[0] + dx, x[1] + dy
    else:
        a1 = ts * v + ts * ts / 2 * vd
        a2 = ts * ts / 2 * v * w
        px = x[0] + a1 * ca.cos(phi) - a2 * ca.sin(phi)
        py = x[1] + a1 * ca.sin(phi) + a2 * ca.cos(phi)
    f = ca.vertcat(px, py, phi + ts * w + ts * ts / 2 * wd, vr + ts * ur, vl + ts * ul)
    tau = ca.vertcat(M11 * ur + M12 * ul + C * w * vl, M12 * ur + M11 * ul - C * w * vr)
    return ca.Function("F", [x, u], [f, tau, v * v + w * w, ca.sumsqr(tau)])


def build(spec, solver):
    F = model(spec.get("robot"), spec.get("disc", "taylor2"))
    n = spec["steps"]
    alpha, beta = spec["alpha"], spec["beta"]
    scale = 1.0 / max(alpha, beta) if max(alpha, beta) > 0 else 1.0
    opti = ca.Opti()
    xs, us = [], []
    for k in range(n + 1):
        xs.append(opti.variable(5))
        if k < n:
            us.append(opti.variable(3))
    cost = 0
    opti.subject_to(xs[0] == ca.DM([*spec["start"], 0, 0]))
    for k in range(n):
        f, tau, ke, tt = F(xs[k], us[k])
        opti.subject_to(xs[k + 1] == f)
        opti.subject_to(opti.bounded(spec["torque"][0], tau, spec["torque"][1]))
        opti.subject_to(opti.bounded(spec["ts"][0], us[k][2], spec["ts"][1]))
        cost += scale * us[k][2] * (alpha * (tt + ke) + beta)
    g = spec["goal"]
    xn = xs[n]
    opti.subject_to(opti.bounded(g[0] - spec["tol_p"], xn[0], g[0] + spec["tol_p"]))
    opti.subject_to(opti.bounded(g[1] - spec["tol_p"], xn[1], g[1] + spec["tol_p"]))
    opti.subject_to(opti.bounded(g[2] - spec["tol_h"], xn[2], g[2] + spec["tol_h"]))
    R, B = derived(spec.get("robot"))[:2]
    v, w = R * (xn[3] + xn[4]) / 2, R * (xn[3] - xn[4]) / (2 * B)
    opti.subject_to(opti.bounded(-spec["tol_v"], v, spec["tol_v"]))
    opti.subject_to(opti.bounded(-spec["tol_v"], w, spec["tol_v"]))
    opti.minimize(cost)
    if solver == "ipopt":
        opti.solver("ipopt", {"expand": True, "print_time": False, "record_time": True},
                    {"tol": 1e-9, "print_level": 0, "max_iter": spec.get("max_iter", 3000)})
    else:
        opti.solver("fatrop", {"expand": True, "print_time": False, "record_time": True, "structure_detection": "auto",
                               "fatrop": {"tol": 1e-9, "print_level": 0, "max_iter": spec.get("max_iter", 3000)}})
    return opti, xs, us, scale


def guesses(spec):
    """Straight-line states at rest with uniform periods of several lengths."""
    n = spec["steps"]
    out = []
    for ts in spec["guess_periods"]:
        for wiggle in (0.0, 0.1):
            xs = []
            for k in range(n + 1):
                f = k / n
                p = [a + f * (b - a) for a, b in zip(spec["start"], spec["goal"])]
                xs.append([p[0], p[1], p[2], wiggle, -wiggle])
            us = [[0.0, 0.0, ts] for _ in range(n)]
            out.append((xs, us))
    return out


def run_casadi(spec, solver, repeat):
    opti, xs, us, scale = build(spec, solver)
    rows = []
    for gx, gu in guesses(spec):
        for x, v in zip(xs, gx):
            opti.set_initial(x, v)
        for u, v in zip(us, gu):
            opti.set_initial(u, v)
        times = []
        for _ in range(repeat):
            try:
                sol = opti.solve()
                st = sol.stats()
            except RuntimeError:
                st = opti.stats()
                sol = None
            times.append(st.get("t_wall_total", float("nan")) * 1e3)
        ok = sol is not None and st.get("success", False)
        obj = float(sol.value(opti.f)) / scale if ok else float("nan")
        rows.append({"ok": ok, "ms": statistics.median(times), "iters": st.get("iter_count", -1), "obj": obj})
    good = [r for r in rows if r["ok"]]
    if not good:
        return {"ms": float("nan"), "iters": -1, "obj": float("nan"), "converged": 0, "starts": len(rows)}
    return {
        "ms": statistics.median(r["ms"] for r in good),
        "iters": int(statistics.median(r["iters"] for r in good)),
        "obj": min(r["obj"] for r in good),
        "converged": len(good),
        "starts": len(rows),
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5, help="solves per guess and solver")
    ap.add_argument("--wheelopt", default=str(ROOT / "target/release/wheelopt"))
    ap.add_argument("--cpu", type=int, default=None,
                    help="run CasADi and wheelopt's one-start solves on this core only (the "
                         "default multi-start keeps every core); default: wherever the kernel "
                         "puts them")
    args = ap.parse_args()
    every_core = os.sched_getaffinity(0)
    if args.cpu is not None:
        # CasADi runs in this process; the one-start benchmark inherits the affinity.
        os.sched_setaffinity(0, {args.cpu})
    def bench(starts):
        # The default multi-start runs its starts in parallel: give it every core back.
        widen = (lambda: os.sched_setaffinity(0, every_core)) if starts != 1 else None
        out = subprocess.check_output(
            [args.wheelopt, "bench", "--json", "--repeat", "21", "--starts", str(starts)],
            preexec_fn=widen)
        return {r["case"]: r for r in json.loads(out)}
    def around(name, work):
        # This VM's speed drifts within minutes: wheelopt is benchmarked right before and right
        # after each case's CasADi solves, and the mean of the two medians is reported.
        before = (bench(1)[name], bench(0)[name])
        result = work()
        after = (bench(1)[name], bench(0)[name])
        mean = lambda a, b: {**a, "median_ms": (a["median_ms"] + b["median_ms"]) / 2}
        return mean(before[0], after[0]), mean(before[1], after[1]), result
    print("wheelopt: 1 = one start from the default guess (one thread); "
          "default = the default multi-start (4 starts + polishing, all cores)")
    where = f"core {args.cpu}" if args.cpu is not None else "any core"
    print(f"CasADi and the one-start runs on {where}; the default multi-start on cores "
          f"{sorted(every_core)}")
    print(f"{'case':<14} {'1: ms':>7} {'it':>4} {'z':>9} | {'default: ms':>11} {'z':>9} | "
          f"{'IPOPT ms':>9} {'it':>4} {'z':>9} | {'FATROP ms':>9} {'it':>4} {'z':>9} | "
          f"{'FATROP/1':>8} {'FATROP/default':>14}")
    for name, file in CASES:
        spec = spec_of(json.loads((ROOT / "examples" / file).read_text()))
        o, d, (ip, fa) = around(name, lambda: (
            run_casadi(spec, "ipopt", args.repeat), run_casadi(spec, "fatrop", args.repeat)))
        print(f"{name:<14} {o['median_ms']:>7.2f} {o['iterations']:>4} {o['objective']:>9.3f} | "
              f"{d['median_ms']:>11.2f} {d['objective']:>9.3f} | "
              f"{ip['ms']:>9.2f} {ip['iters']:>4} {ip['obj']:>9.3f} | "
              f"{fa['ms']:>9.2f} {fa['iters']:>4} {fa['obj']:>9.3f} | "
              f"{fa['ms'] / o['median_ms']:>7.1f}x {fa['ms'] / d['median_ms']:>13.1f}x", flush=True)
        print(f"{'':<14} converged starts: IPOPT {ip['converged']}/{ip['starts']}, "
              f"FATROP {fa['converged']}/{fa['starts']}", file=sys.stderr)


if __name__ == "__main__":
    main()
