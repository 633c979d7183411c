#!/usr/bin/env bash
# The browser test of `ibo serve`: headless Chromium (Debian's package) driven by playwright-core.
# Installs what is missing (chromium via apt-get, playwright-core via npm ci), builds the
# binary and runs tests/browser/gui.test.mjs with node's test runner. Screenshots go to
# artifacts/browser/ (git-ignored).
# Usage: ./scripts/browser-test.sh
set -euo pipefail
cd "$(dirname "$0")/.."
if [ ! -x /usr/bin/chromium ]; then
    echo "== installing chromium (Debian package)"
    apt-get update
    apt-get install -y chromium
fi
if ! command -v node >/dev/null || ! command -v npm >/dev/null; then
    echo "== installing node and npm (Debian packages)"
    apt-get update
    apt-get install -y nodejs npm
fi
if [ ! -d tests/browser/node_modules/playwright-core ] || [ ! -d tests/browser/node_modules/axe-core ]; then
    echo "== npm ci (tests/browser)"
    (cd tests/browser && npm ci --no-audit --no-fund)
fi
# The test build (dependencies optimized, see Cargo.toml's profiles) is enough for a page test
# and is already built by `cargo test`; IBO_BIN=target/release/ibo tests a release binary.
echo "== cargo build -p ibo-cli"
cargo build --locked -p ibo-cli
target_dir="${CARGO_TARGET_DIR:-target}"
export IBO_BIN="${IBO_BIN:-$target_dir/debug/ibo}"
echo "== browser test (headless chromium, $IBO_BIN)"
node --test --test-concurrency=1 tests/browser/gui.test.mjs
