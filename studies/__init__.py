"""Closed-loop studies: the plant protocol, simulation harness, metrics and reports.

Every public name is loaded on first use: ``import studies`` imports neither numpy nor
SciPy, so the command line answers a bad option or study file without those imports, and
``python -m studies`` can limit the BLAS threads before numpy is loaded (``studies._blas``).
"""

from __future__ import annotations

import importlib
from typing import Any

__all__ = [
    "CONTROLLERS",
    "METRICS",
    "PLANTS",
    "SIGNAL_UNITS",
    "Controller",
    "LoopOptions",
    "OpenLoop",
    "Plant",
    "Quantizer",
    "RecordField",
    "RunSpec",
    "Trajectory",
    "build_run",
    "positioning_metrics",
    "simulate",
    "simulate_run",
]

_LAZY = {
    "CONTROLLERS": "studies.registry",
    "PLANTS": "studies.registry",
    "RunSpec": "studies.run",
    "build_run": "studies.build",
    "simulate_run": "studies.build",
    "METRICS": "studies.metrics",
    "positioning_metrics": "studies.metrics",
    "SIGNAL_UNITS": "studies.plant",
    "Plant": "studies.plant",
    "RecordField": "studies.trajectory",
    "Trajectory": "studies.trajectory",
    "Controller": "studies.harness",
    "LoopOptions": "studies.loop",
    "Quantizer": "studies.loop",
    "OpenLoop": "studies.harness",
    "simulate": "studies.harness",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'studies' has no attribute {name!r}")
