#!/usr/bin/env bash
# The ROS2 layer: crate ibo-ros2 and the `ros2` feature of ibo-cli, end to end over DDS,
# including the interop test against Eclipse Cyclone DDS (Python, pinned below).
# Every DDS participant runs in a private network namespace that the tests create themselves
# (`unshare --net`, then lo up + multicast + a 224.0.0.0/4 route): never on the host network.
# Needs root (for unshare), util-linux, iproute2, python3 with pip. scripts/test.sh calls it.
set -euo pipefail
cd "$(dirname "$0")/.."
CYCLONEDDS_VERSION=11.0.1
for tool in unshare ip python3; do
    command -v "$tool" >/dev/null || { echo "ros2-test: $tool is missing" >&2; exit 1; }
done
echo "== pip install cyclonedds==$CYCLONEDDS_VERSION (the Python robot of the interop test)"
python3 -m pip install --quiet --disable-pip-version-check --root-user-action=ignore \
    "cyclonedds==$CYCLONEDDS_VERSION"
python3 -c "import cyclonedds.domain"
echo "== cargo clippy: ibo-ros2, ibo-cli --features ros2 (warnings denied)"
cargo clippy -p ibo-ros2 --all-targets --locked -- -D warnings
cargo clippy -p ibo-cli --features ros2 --all-targets --locked -- -D warnings
echo "== cargo test -p ibo-ros2"
cargo test -p ibo-ros2 --locked
echo "== cargo test -p ibo-cli --features ros2 --test ros2 (two processes over DDS; CycloneDDS)"
cargo test -p ibo-cli --features ros2 --locked --test ros2
