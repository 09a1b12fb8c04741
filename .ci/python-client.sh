#!/usr/bin/env bash
# A typed client generated from openapi/openapi.json with openapi-python-client (PyPI), used
# against the real server: Example 1 solved, Example 3's sweep run and an error read, all
# through the generated models.
# Usage: .ci/python-client.sh BINARY
set -euo pipefail
bin=${1:?usage: python-client.sh BINARY}
cd "$(dirname "$0")/.."
venv=${WHEELOPT_CLIENT_VENV:-/tmp/wheelopt-client-venv}
if [ ! -x "$venv/bin/openapi-python-client" ]; then
  python3 -m venv "$venv" 2>/dev/null || {
    apt-get update -qq && apt-get install -y -qq python3-venv >/dev/null
    python3 -m venv "$venv"
  }
  "$venv/bin/pip" install -q 'openapi-python-client>=0.29,<0.30' httpx attrs python-dateutil
fi
out=$(mktemp -d)
port=18093
"$bin" serve --addr "127.0.0.1:$port" >"$out/server.log" 2>&1 &
pid=$!
trap 'kill $pid 2>/dev/null || true; rm -rf "$out"' EXIT
"$venv/bin/openapi-python-client" generate --path openapi/openapi.json \
  --output-path "$out/wheelopt_client" --meta none >"$out/generate.log" 2>&1 || {
  cat "$out/generate.log"
  exit 1
}
for _ in $(seq 50); do
  curl -fs "http://127.0.0.1:$port/healthz" >/dev/null 2>&1 && break
  sleep 0.1
done
PYTHONPATH="$out" "$venv/bin/python" .ci/python_client.py "http://127.0.0.1:$port"
