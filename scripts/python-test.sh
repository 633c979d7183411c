#!/usr/bin/env bash
# The Python package's tests: makes a venv under target/ (once), installs the test's
# dependencies from PyPI (numpy, pytest, gymnasium, optuna), installs the package from this
# clone with the README's command (`pip install ./python`: maturin builds crates/ibo-python in
# release mode into the shared target/), builds the Rust binaries the tests compare with, and
# runs python/tests with pytest.
# Usage: ./scripts/python-test.sh [pytest arguments]
set -euo pipefail
cd "$(dirname "$0")/.."
target_dir="${CARGO_TARGET_DIR:-target}"
venv="$target_dir/python-venv"
if [ ! -x "$venv/bin/python" ]; then
    echo "== python venv ($venv)"
    python3 -m venv "$venv"
    "$venv/bin/pip" install --quiet --upgrade pip
fi
"$venv/bin/pip" install --quiet numpy pytest gymnasium optuna
echo "== pip install ./python (maturin, release build)"
"$venv/bin/pip" install --quiet --force-reinstall --no-deps ./python
echo "== cargo build (the ibo command and the optimizer_state example the tests compare with)"
cargo build --locked -p ibo-cli
# With the workspace's feature set, so that `cargo test --workspace`'s build is reused.
cargo build --locked --workspace --exclude ibo-ros2 --example optimizer_state
echo "== pytest python/tests"
# Run from python/tests' parent's parent so that `import ibo` finds the installed package,
# not the source tree (which has no compiled module).
cd "$target_dir"
IBO_BIN_DIR="$(pwd)/debug" "$(pwd)/python-venv/bin/python" -m pytest -q -p no:cacheprovider \
    "$OLDPWD/python/tests" "$@"
