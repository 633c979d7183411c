#!/usr/bin/env bash
# Every test of the project: formatting, lints (warnings denied), and the whole test suite.
# Usage: ./scripts/test.sh   (needs only a Rust toolchain and python3)
set -euo pipefail
cd "$(dirname "$0")/.."
echo "== cargo fmt --check"
cargo fmt --all -- --check
echo "== cargo clippy (warnings denied)"
cargo clippy --workspace --all-targets --locked -- -D warnings
echo "== cargo test"
cargo test --workspace --locked
