#!/usr/bin/env bash
# The Dockerfile's build and runtime steps, run as plain shell steps: no Docker engine
# is available in CI. Installs the package non-editable into a fresh venv (as the
# build stage does), compiles the kernels into a fixed NUMBA_CACHE_DIR, then starts the
# entrypoint on loopback and runs the HEALTHCHECK command against it.
set -euo pipefail
cd "$(dirname "$0")/.."
work="$(mktemp -d)"
server_pid=""
cleanup() {
    if [[ -n "$server_pid" ]]; then kill "$server_pid" 2>/dev/null || true; fi
    rm -rf "$work"
}
trap cleanup EXIT

python3 -m venv "$work/venv"
"$work/venv/bin/pip" install --quiet .
export NUMBA_CACHE_DIR="$work/numba-cache"
"$work/venv/bin/python" -c "from wayplan.engine import Engine; from wayplan.settings import WayplanSettings; Engine(WayplanSettings()).warmup()"
test -n "$(ls -A "$NUMBA_CACHE_DIR")"

port="$("$work/venv/bin/python" -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')"
WAYPLAN_PORT="$port" "$work/venv/bin/wayplan" serve --host 127.0.0.1 --no-zenoh &
server_pid=$!
for _ in $(seq 1 60); do
    if WAYPLAN_PORT="$port" "$work/venv/bin/python" -c "import os, sys, urllib.request; port = os.environ.get('WAYPLAN_PORT', '8000'); sys.exit(urllib.request.urlopen('http://127.0.0.1:' + port + '/healthz', timeout=2).status != 200)" 2>/dev/null; then
        echo "dockerfile steps: install, kernel cache and healthcheck OK"
        exit 0
    fi
    sleep 1
done
echo "dockerfile steps: /healthz never answered" >&2
exit 1
