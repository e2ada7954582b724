"""Study results folders for the tests, in the runner's layout (docs/studies.md).

``run_folder`` runs every case of a study (``run_case`` with its trajectory) and writes
``study.json``, ``cases/<id>.json`` and ``cases/<id>.npz`` as the runner does;
``fabricated_folder`` writes case files whose metrics and statuses are given by formulas
of the varied values (answers known by construction). ``old_format=True`` writes the
layout of before the trajectories were saved (study.json with a ``cases`` map and no
``format``; case files without ``variation`` and ``trajectory``).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

from studies.metrics import metric_units
from studies.mismatch import MODEL_VERSION, StudySpec, evaluation_key, run_case

#: The model version of fabricated results: none the code has (their cases are stale).
FABRICATED = 0


def _study_json(spec: StudySpec, old_format: bool, ids_listed: bool = True) -> dict[str, Any]:
    """study.json as the runner writes it (``ids_listed``: with the case ids, as from this
    version on; without them, as the previous version wrote it), or in the earliest layout
    (``old_format``: a ``cases`` map and no format)."""
    cases = spec.cases()
    if not old_format:
        return spec.study_json([c.case_id for c in cases] if ids_listed else None)
    return {
        "name": spec.name,
        "description": spec.description,
        "base": spec.base.to_dict(),
        "grid": spec.grid,
        "monte_carlo": spec.monte_carlo,
        "metrics": list(spec.metrics),
        "cases": {c.case_id: c.label for c in cases},
    }


def _write(out: Path, result: dict[str, Any]) -> None:
    (out / "cases" / f"{result['case_id']}.json").write_text(
        json.dumps(result, indent=1, default=float)
    )


def run_folder(
    spec: StudySpec,
    out: Path,
    *,
    shape_interval: float | None = 0.05,
    old_format: bool = False,
) -> Path:
    """Run every distinct case of ``spec`` and write its results folder ``out``."""
    (out / "cases").mkdir(parents=True, exist_ok=True)
    (out / "study.json").write_text(json.dumps(_study_json(spec, old_format), indent=1))
    done: set[str] = set()
    for case in spec.cases():
        if case.case_id in done:
            continue
        done.add(case.case_id)
        result, traj = run_case(case.config, return_trajectory=True, shape_interval=shape_interval)
        result = dict(
            result, label=case.label, model_version=MODEL_VERSION, evaluation=evaluation_key()
        )
        if not old_format:
            traj.save(out / "cases" / f"{case.case_id}.npz")
            result.update(variation=case.variation, trajectory=f"{case.case_id}.npz")
        _write(out, result)
    return out


def full_metrics(**values: float) -> dict[str, Any]:
    """A full metrics dict (every registered metric) with some values set."""
    out: dict[str, Any] = {key: 1.0 for key in metric_units()}
    out.update(bound_violations=0, clip_count=0, solver_failures=0, completed=True)
    out.update(values)
    return out


def fabricated_folder(
    spec: StudySpec,
    out: Path,
    metrics: Callable[[dict[str, Any]], dict[str, Any] | None],
    status: Callable[[dict[str, Any]], str] = lambda v: "ok",
    *,
    old_format: bool = False,
    ids_listed: bool = True,
) -> Path:
    """Case files for every case of ``spec`` from formulas of its variation (nominal: {});
    ``old_format`` and ``ids_listed``: study.json's layout (see :func:`_study_json`)."""
    (out / "cases").mkdir(parents=True, exist_ok=True)
    text = json.dumps(_study_json(spec, old_format, ids_listed), indent=1)
    (out / "study.json").write_text(text)
    done: set[str] = set()
    for case in spec.cases():
        if case.case_id in done:
            continue
        done.add(case.case_id)
        st = status(case.variation)
        result = {
            "case_id": case.case_id,
            "label": case.label,
            "config": case.config,
            "status": st,
            "reason": None if st == "ok" else f"{st}: fabricated",
            "metrics": metrics(case.variation),
            "wall_time_s": 0.01,
            "model_version": FABRICATED,
        }
        if not old_format:
            result.update(variation=case.variation, trajectory=None)
        _write(out, result)
    return out
