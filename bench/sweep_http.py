#!/usr/bin/env python3
"""Example 3's 25-point sweep through a running `wheelopt serve`, as a fleet planner would send it.

Starts one server per binary given (`--wheelopt`, repeatable: compare two builds on the same
machine), warms each up with two requests, then sends `examples/example3-sweep.json` to
`POST /sweep` `--repeat` times per server, alternating between the servers so that the machine's
drift hits all alike. Prints, per binary, the median and minimum of the response's
`summary.wall_time_ms` and of the client's round trip (request sent to body read).

    cargo build --release
    python3 bench/sweep_http.py [--repeat 21] [--wheelopt target/release/wheelopt ...]

Standard library only; not used by the tests.
"""
import argparse
import json
import pathlib
import socket
import statistics
import subprocess
import time
import urllib.request

ROOT = pathlib.Path(__file__).resolve().parent.parent


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_ready(url, proc):
    for _ in range(200):
        if proc.poll() is not None:
            raise SystemExit(f"server exited with status {proc.returncode}")
        try:
            with urllib.request.urlopen(url + "/healthz", timeout=1):
                return
        except OSError:
            time.sleep(0.05)
    raise SystemExit("server did not answer /healthz")


def sweep(url, body):
    req = urllib.request.Request(url + "/sweep", data=body,
                                 headers={"content-type": "application/json"})
    t0 = time.perf_counter()
    with urllib.request.urlopen(req, timeout=60) as r:
        out = json.loads(r.read())
    return out["summary"]["wall_time_ms"], (time.perf_counter() - t0) * 1e3


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=21)
    ap.add_argument("--wheelopt", action="append",
                    help="binary to serve (repeat to compare builds; default target/release/wheelopt)")
    args = ap.parse_args()
    bins = args.wheelopt or [str(ROOT / "target/release/wheelopt")]
    body = (ROOT / "examples/example3-sweep.json").read_bytes()
    servers = []
    try:
        for b in bins:
            port = free_port()
            proc = subprocess.Popen([b, "serve", "--addr", f"127.0.0.1:{port}"],
                                    stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            url = f"http://127.0.0.1:{port}"
            servers.append((b, url, proc))
            wait_ready(url, proc)
        for _, url, _ in servers:
            for _ in range(2):
                sweep(url, body)
        samples = {b: [] for b in bins}
        for _ in range(args.repeat):
            for b, url, _ in servers:
                samples[b].append(sweep(url, body))
        for b in bins:
            wall = [w for w, _ in samples[b]]
            trip = [t for _, t in samples[b]]
            print(f"{b}: summary.wall_time_ms median {statistics.median(wall):.1f} "
                  f"(min {min(wall):.1f}); round trip median {statistics.median(trip):.1f} "
                  f"(min {min(trip):.1f}) over {args.repeat} sweeps")
    finally:
        for _, _, proc in servers:
            proc.terminate()
            proc.wait()


if __name__ == "__main__":
    main()
