#!/usr/bin/env bash
# Every test of the project: formatting, lints (warnings denied), and the whole test suite.
# Usage: ./scripts/test.sh   (needs a Rust toolchain, python3 with pip, and root for unshare)
set -euo pipefail
cd "$(dirname "$0")/.."
echo "== cargo fmt --check"
cargo fmt --all -- --check
echo "== cargo clippy (warnings denied)"
cargo clippy --workspace --all-targets --locked -- -D warnings
echo "== cargo test"
cargo test --workspace --locked --exclude ibo-ros2
echo "== ROS2 (ibo-ros2, ibo-cli --features ros2, CycloneDDS interop; private network namespaces)"
./scripts/ros2-test.sh
echo "== browser test (ibo serve in headless chromium)"
./scripts/browser-test.sh
