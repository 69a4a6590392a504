"""Shared fixtures: bundled sessions as plain data and as validated sessions."""

from __future__ import annotations

import os

# One BLAS thread: the suite's matrices are small, and threaded BLAS under a
# loaded 2-core machine spins far slower than a single thread.
for _name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_name, "1")
# One design process per job: the suite already runs on every core (pytest-xdist),
# and worker processes on top would oversubscribe them.  The tests of the design
# processes ask for workers=2 themselves.
os.environ.setdefault("FLAPTUI_WORKERS", "1")

import copy  # noqa: E402
import json  # noqa: E402

import pytest  # noqa: E402

from core.session import bundled_path, validate  # noqa: E402


@pytest.fixture(scope="session")
def great_belt_data() -> dict:
    return json.loads(bundled_path("great-belt").read_text())


@pytest.fixture
def gb_data(great_belt_data) -> dict:
    """A fresh, mutable copy of the Great Belt session data."""
    return copy.deepcopy(great_belt_data)


@pytest.fixture(scope="session")
def great_belt(great_belt_data):
    return validate(great_belt_data)
