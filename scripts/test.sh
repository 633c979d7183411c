#!/usr/bin/env bash
# Every test of the project: formatting, lints (warnings denied), the whole test suite, the
# ROS2, Slurm and browser tests, the Python package's tests, and the schemathesis contract test
# of the web API.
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
echo "== Slurm (ibo optimize --workers with srun, a one-node cluster in a private network namespace)"
./scripts/slurm-test.sh
echo "== browser test (ibo serve in headless chromium)"
./scripts/browser-test.sh
echo "== Python package (maturin build into a venv under target/, pytest)"
./scripts/python-test.sh
echo "== contract test (schemathesis against the served OpenAPI document, every check)"
./scripts/schemathesis-test.sh --seed 1
