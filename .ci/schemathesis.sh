#!/usr/bin/env bash
# Contract fuzzing: schemathesis against openapi/openapi.json and a server on 127.0.0.1.
# Usage: .ci/schemathesis.sh BINARY [SECONDS]
#
# Every check runs except positive_data_acceptance: some rules span several fields (an interval's
# min must be below its max, a warm start needs `steps` rows, a sweep at most 2500 points) and
# JSON Schema cannot express them, so schema-valid requests that break them are rightly answered
# 422. The check that invalid data is rejected (negative_data_rejection) still runs.
#
# `--checks all` includes max_response_time with a 10 s limit. The server is started with a
# 10 s ceiling on `solver.time_limit_ms` (a solve answers within its limit) and an 8 s budget per
# sweep (the points not reached answer `time_limit`), so every answer is due within 10 s.
set -euo pipefail
bin=${1:?usage: schemathesis.sh BINARY [SECONDS]}
budget=${2:-180}
cd "$(dirname "$0")/.."
venv=${WHEELOPT_CI_VENV:-/tmp/wheelopt-ci-venv}
if [ ! -x "$venv/bin/schemathesis" ]; then
  python3 -m venv "$venv" 2>/dev/null || {
    apt-get update -qq && apt-get install -y -qq python3-venv >/dev/null
    python3 -m venv "$venv"
  }
  "$venv/bin/pip" install -q 'schemathesis>=4,<5'
fi
port=18091
"$bin" serve --addr "127.0.0.1:$port" --max-in-flight 4 \
  --max-time-limit-ms 10000 --max-sweep-time-ms 8000 >/tmp/wheelopt-schemathesis.log 2>&1 &
pid=$!
trap 'kill $pid 2>/dev/null || true' EXIT
for _ in $(seq 50); do
  "$bin" healthcheck --addr "127.0.0.1:$port" && break
  sleep 0.2
done
"$venv/bin/schemathesis" run openapi/openapi.json --url "http://127.0.0.1:$port" \
  --checks all --exclude-checks positive_data_acceptance \
  --max-examples 25 --seed 1 --max-time "$budget" --request-timeout 70 --workers 2 --no-color
