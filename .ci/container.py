#!/usr/bin/env python3
"""Re-enacts the Dockerfile where no container engine runs.

The build stage runs on exactly the files its COPY lines name, copied into an empty directory
(WORKDIR maps into it), with its RUN lines in order. The runtime stage's files are laid out the
same way; the binary then runs as the image's USER, with only the image's ENV, its ENTRYPOINT and
CMD, until its HEALTHCHECK command passes; STOPSIGNAL must then stop it cleanly.

Usage: .ci/container.py [--keep DIR]
"""
import json
import os
import shlex
import shutil
import signal
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def instructions(path):
    """(KEYWORD, argument) per instruction, continuation lines joined, comments dropped."""
    out, pending = [], ""
    for line in open(path, encoding="utf-8"):
        line = line.rstrip("\n")
        if not pending and (not line.strip() or line.lstrip().startswith("#")):
            continue
        if line.endswith("\\"):
            pending += line[:-1] + " "
            continue
        line = pending + line
        pending = ""
        keyword, _, arg = line.strip().partition(" ")
        out.append((keyword.upper(), arg.strip()))
    return out


def exec_form(arg):
    """A JSON-array (exec form) argument as a list, or a shell-form one under sh -c."""
    arg = arg.strip()
    return json.loads(arg) if arg.startswith("[") else ["/bin/sh", "-c", arg]


def inside(root, path):
    """An image path (absolute) placed under root."""
    return os.path.join(root, path.lstrip("/"))


def copy(sources, dest, src_root, dest_root, workdir):
    target = dest if dest.startswith("/") else os.path.join(workdir, dest)
    target = inside(dest_root, target)
    many = len(sources) > 1 or dest.endswith("/")
    for s in sources:
        src = inside(src_root, s) if src_root != ROOT else os.path.join(ROOT, s)
        to = os.path.join(target, os.path.basename(s.rstrip("/"))) if many else target
        os.makedirs(os.path.dirname(to.rstrip("/")) or "/", exist_ok=True)
        if os.path.isdir(src):
            shutil.copytree(src, to, dirs_exist_ok=True)
        else:
            shutil.copy2(src, to)


def main():
    keep = sys.argv[2] if len(sys.argv) > 2 and sys.argv[1] == "--keep" else None
    base = keep or tempfile.mkdtemp(prefix="wheelopt-container-")
    os.chmod(base, 0o755)
    stages, current = {}, None
    for keyword, arg in instructions(os.path.join(ROOT, "Dockerfile")):
        if keyword == "FROM":
            name = arg.split()[-1] if " AS " in arg.upper() else str(len(stages))
            current = {"root": os.path.join(base, name), "workdir": "/", "env": {}, "user": None}
            os.makedirs(current["root"], exist_ok=True)
            os.chmod(current["root"], 0o755)
            stages[name.lower()] = current
            continue
        st = current
        if keyword == "WORKDIR":
            st["workdir"] = os.path.join(st["workdir"], arg)
            os.makedirs(inside(st["root"], st["workdir"]), exist_ok=True)
        elif keyword == "COPY":
            words = shlex.split(arg)
            src_root = ROOT
            if words[0].startswith("--from="):
                src_root = stages[words[0].split("=", 1)[1].lower()]["root"]
                words = words[1:]
            copy(words[:-1], words[-1], src_root, st["root"], st["workdir"])
        elif keyword == "RUN":
            if st is stages.get("build"):
                cwd = inside(st["root"], st["workdir"])
                print(f"[build] RUN {arg}", flush=True)
                subprocess.run(["bash", "-euo", "pipefail", "-c", arg], cwd=cwd, check=True)
            # Runtime RUN lines set up the OS image (a user account): nothing to re-enact here.
        elif keyword == "ENV":
            key, _, value = arg.partition("=")
            st["env"][key.strip()] = value.strip()
        elif keyword == "USER":
            st["user"] = arg
        elif keyword in ("ENTRYPOINT", "CMD"):
            st[keyword.lower()] = exec_form(arg)
        elif keyword == "HEALTHCHECK":
            st["healthcheck"] = exec_form(arg.split(" CMD ", 1)[1])
        elif keyword == "STOPSIGNAL":
            st["stopsignal"] = getattr(signal, arg)
    image = current
    root = image["root"]
    bindir = inside(root, "/usr/local/bin")
    env = {"PATH": f"{bindir}:/usr/bin:/bin", **image["env"]}
    uid = image["user"]
    as_user = ["setpriv", f"--reuid={uid}", f"--regid={uid}", "--clear-groups"]
    command = image.get("entrypoint", []) + image.get("cmd", [])
    print(f"[image] {' '.join(command)} as uid {uid} with {image['env']}", flush=True)
    server = subprocess.Popen(as_user + command, env=env, cwd=root)
    healthy = False
    deadline = time.time() + 30
    try:
        while time.time() < deadline and server.poll() is None:
            check = subprocess.run(as_user + image["healthcheck"], env=env, cwd=root)
            if check.returncode == 0:
                healthy = True
                break
            time.sleep(0.5)
        if not healthy:
            sys.exit(f"the HEALTHCHECK never passed (server exit: {server.poll()})")
        print("[image] HEALTHCHECK passed", flush=True)
        server.send_signal(image.get("stopsignal", signal.SIGTERM))
        code = server.wait(timeout=40)
        if code != 0:
            sys.exit(f"the server exited {code} on its STOPSIGNAL")
        print("[image] stopped cleanly on its STOPSIGNAL", flush=True)
    finally:
        if server.poll() is None:
            server.kill()
        if not keep:
            shutil.rmtree(base, ignore_errors=True)


if __name__ == "__main__":
    main()
