"""Closed-loop studies: the plant protocol, simulation harness, metrics and reports.

Every public name is loaded on first use: ``import studies`` imports neither numpy nor
SciPy, so the command line answers a bad option or study file without those imports, and
``python -m studies`` can limit the BLAS threads before numpy is loaded (``studies._blas``).
"""

from __future__ import annotations

import importlib
from typing import Any

__all__ = [
    "METRICS",
    "SIGNAL_UNITS",
    "Controller",
    "LoopOptions",
    "OpenLoop",
    "Plant",
    "Quantizer",
    "RecordField",
    "Trajectory",
    "positioning_metrics",
    "simulate",
]

_LAZY = {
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
