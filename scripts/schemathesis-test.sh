#!/usr/bin/env bash
# Contract test of `ibo serve`: schemathesis (PyPI, pinned) fuzzes the served /openapi.json
# with every check and compares the server's behaviour with the document.
# Does not build: uses ${IBO_BIN:-target/debug/ibo}. Loopback traffic only.
# Usage: ./scripts/schemathesis-test.sh [extra schemathesis run options, e.g. --seed 1]
set -euo pipefail
cd "$(dirname "$0")/.."
ST_VERSION=4.32.5
venv=target/schemathesis-venv
bin="$(realpath "${IBO_BIN:-target/debug/ibo}")"

# (a) The venv with the pinned schemathesis, made once.
have="$("$venv/bin/python" -c 'import importlib.metadata as m; print(m.version("schemathesis"))' 2>/dev/null || true)"
if [ "$have" != "$ST_VERSION" ]; then
    echo "== installing schemathesis $ST_VERSION into $venv"
    python3 -m venv "$venv"
    "$venv/bin/pip" install --quiet "schemathesis==$ST_VERSION"
fi
st="$(realpath "$venv/bin/schemathesis")"

# (b) A server on a free loopback port with a fresh session in a temp dir; cleaned up on exit.
tmp="$(mktemp -d)"
server_pid=""
cleanup() {
    if [ -n "$server_pid" ]; then kill "$server_pid" 2>/dev/null || true; wait "$server_pid" 2>/dev/null || true; fi
    rm -rf "$tmp"
}
trap cleanup EXIT
"$bin" serve --port 0 --session "$tmp/s.sqlite" --episodes 40 --every 3 --init 3 --candidates 64 \
    >"$tmp/server.out" 2>"$tmp/server.err" &
server_pid=$!

# (c) The URL from the server's "open http://127.0.0.1:PORT/" line (30 s at most).
url=""
for _ in $(seq 300); do
    url="$(sed -n 's|^open \(http://[^ ]*/\)$|\1|p' "$tmp/server.out" | head -n1)"
    [ -n "$url" ] && break
    kill -0 "$server_pid" 2>/dev/null || { cat "$tmp/server.err" >&2; echo "ibo serve exited" >&2; exit 1; }
    sleep 0.1
done
[ -n "$url" ] || { echo "no URL from ibo serve" >&2; exit 1; }
echo "== schemathesis $ST_VERSION against ${url}openapi.json"

# (d) Every check, bounded examples; run in the temp dir so .hypothesis/.schemathesis stay out
# of the repo. The SSE stream /api/events needs the request timeout.
# A valid-looking answer can still be refused for what the schema cannot say: 409 when no
# query of that episode is open, 422 when x_user has the wrong length or leaves the bounds.
cat >"$tmp/schemathesis.toml" <<'TOML'
[checks.positive_data_acceptance]
expected-statuses = ["2xx", "401", "404", "409", "422"]
TOML
status=0
(cd "$tmp" && "$st" run "${url}openapi.json" --checks all --max-examples 50 \
    --request-timeout 5 --no-color "$@") || status=$?

# (e) The trap stops the server; exit with schemathesis' status.
exit "$status"
