"""Shared fixtures: the Rust binaries the package is compared with. scripts/python-test.sh
builds them (`cargo build -p ibo-cli` and the ibo-core example `optimizer_state`) and passes
their directory in IBO_BIN_DIR (default: target/debug of this clone)."""

import os
import pathlib

import pytest

import ibo

# The tests test the installed package (the wheel `pip install ./python` built), never the
# source tree, which has no compiled module.
assert "site-packages" in ibo.__file__, f"ibo imported from {ibo.__file__}"

ROOT = pathlib.Path(__file__).resolve().parents[2]


def _binary(name: str) -> pathlib.Path:
    directory = pathlib.Path(os.environ.get("IBO_BIN_DIR", ROOT / "target" / "debug"))
    path = directory / name
    if not path.exists():
        pytest.fail(
            f"{path} is missing: run ./scripts/python-test.sh, which builds it, or set IBO_BIN_DIR"
        )
    return path


@pytest.fixture(scope="session")
def ibo_bin() -> pathlib.Path:
    """The `ibo` command."""
    return _binary("ibo")


@pytest.fixture(scope="session")
def state_tool() -> pathlib.Path:
    """crates/ibo-core/examples/optimizer_state.rs, built."""
    return _binary(os.path.join("examples", "optimizer_state"))
