"""Model-mismatch studies: study files, the case function and its evaluation, the sweep
runner, the results table and the report.

Names are loaded on first use (PEP 562), so reading and checking a study file does not
import the simulator.
"""

from __future__ import annotations

import importlib
from typing import Any

_NAMES = {
    "studies.mismatch.case": (
        "MODEL_VERSION",
        "PARAMETER_ERRORS",
        "CaseStatus",
        "Evaluation",
        "Simulation",
        "build_case",
        "case_id",
        "evaluate_case",
        "evaluation_key",
        "run_case",
        "simulate_case",
    ),
    "studies.mismatch.dataset": (
        "STATUSES",
        "SkippedCaseWarning",
        "load_results",
        "read_study",
        "write_tables",
    ),
    "studies.mismatch.runner": (
        "Interrupted",
        "StudyResults",
        "read_case_file",
        "run_study",
        "stored_results",
    ),
    "studies.mismatch.spec": (
        "DEFAULT_MAX_CASES",
        "Case",
        "StudySpec",
        "load_study",
        "study_from_dict",
    ),
}
_LAZY = {name: module for module, names in _NAMES.items() for name in names}

__all__ = sorted(_LAZY)


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'studies.mismatch' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *_LAZY])
