"""Shared fixtures of the Python-side tests (run by `.ci/clients.sh` in a venv).

`ISLC` is the binary under test: `$ISLC_BIN`, else `target/release/islc` of this checkout.
"""

import os
import pathlib
import shutil

import pytest

REPO = pathlib.Path(__file__).resolve().parents[2]
ISLC = os.environ.get("ISLC_BIN") or str(REPO / "target" / "release" / "islc")


def pytest_configure(config):
    if not (os.path.isfile(ISLC) and os.access(ISLC, os.X_OK)):
        raise pytest.UsageError(f"no islc binary at {ISLC} (build it: cargo build --release, or set ISLC_BIN)")


@pytest.fixture
def repo():
    return REPO


@pytest.fixture
def islc_bin():
    return ISLC


@pytest.fixture
def t_intersection(tmp_path):
    """examples/t_intersection.isl copied into a temporary directory."""
    p = tmp_path / "t.isl"
    shutil.copy(REPO / "examples" / "t_intersection.isl", p)
    return p
