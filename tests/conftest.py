"""Shared fixtures. Rerun never phones home from the test suite."""

from __future__ import annotations

import os

import pytest

os.environ.setdefault("RERUN_ANALYTICS", "0")
os.environ.setdefault("MPLBACKEND", "Agg")

from fem_plant.rig import RigSpec


@pytest.fixture(scope="session")
def paper_rig() -> RigSpec:
    """The paper's rig (Tables II to IV with docs/modeling.md G1 to G8)."""
    return RigSpec.paper()
