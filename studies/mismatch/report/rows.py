"""The cases' results as the report reads them, and one-parameter slices through them.

Each result becomes a :class:`_Row` (its varied values, status, metrics, a readable
label). A grid point equal to the nominal configuration shares its ``case_id``; the
report lists each distinct case once.

Status: ``ok`` (completed and not diverging), ``unstable`` (a divergence criterion of
:mod:`studies.mismatch.case` held) or ``failed`` (the plant or controller raised).

The *nominal slice* of a parameter P is the set of cases whose other varied parameters
are at their nominal values. When that slice holds fewer than two values of P (a grid
without the nominal value of another parameter), the closest grid values to nominal are
used instead, and the report says which (:func:`_slice`, :func:`_fixed_text`).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from studies.mismatch.case import case_id as config_case_id
from studies.mismatch.report._format import _is_number
from studies.mismatch.report.parameters import Parameter, _value_of, study_parameters
from studies.mismatch.spec import StudySpec

_STATUSES: tuple[str, ...] = ("ok", "unstable", "failed")


@dataclass(frozen=True)
class _Row:
    """One case's result, flattened for the report."""

    index: int
    case_id: str
    label: str
    status: str
    reason: str | None
    values: dict[str, Any]
    metrics: dict[str, Any]
    is_nominal: bool
    pretty: str
    wall_time_s: float
    config: dict[str, Any]

    def metric(self, name: str) -> float:
        """The metric as a float; NaN when absent or not a number."""
        value = self.metrics.get(name)
        if isinstance(value, bool):
            return float(value)
        return float(value) if isinstance(value, int | float) else math.nan


def _pretty(values: dict[str, Any], params: Sequence[Parameter], is_nominal: bool) -> str:
    """A readable label of a case: its varied values with names and units."""
    if is_nominal:
        return "nominal"
    parts = [f"{p.name} {p.format(values[p.key])}" for p in params]
    return ", ".join(parts) or "nominal"


def _rows(spec: StudySpec, results: Sequence[dict[str, Any]]) -> list[_Row]:
    nominal_id = config_case_id(spec.base)
    labels = {c.case_id: c.label for c in spec.cases()}
    params = study_parameters(spec, results)
    rows: list[_Row] = []
    seen: set[str] = set()
    for result in results:
        config = result.get("config", {})
        index = len(rows)
        cid = str(result.get("case_id", config_case_id(config) if config else f"case{index}"))
        if cid in seen:
            continue  # a grid point that is the nominal case: the same case, reported once
        seen.add(cid)
        metrics = result.get("metrics") or {}
        values = {key: _value_of(config, key) for key in spec.varied_keys}
        rows.append(
            _Row(
                index=index,
                case_id=cid,
                label=str(result.get("label") or labels.get(cid) or f"case {cid}"),
                status=str(result.get("status", "failed")),
                reason=result.get("reason"),
                values=values,
                metrics=dict(metrics),
                is_nominal=cid == nominal_id,
                pretty=_pretty(values, params, cid == nominal_id),
                wall_time_s=float(result.get("wall_time_s", math.nan)),
                config=config,
            )
        )
    return rows


def _closeness(param: Parameter, value: Any) -> tuple[float, float, int]:
    """Sort key: nominal first, then the closest values (then the smallest, then listed)."""
    if value == param.nominal:
        return (0.0, 0.0, 0)
    index = param.values.index(value) if value in param.values else len(param.values)
    if _is_number(value) and _is_number(param.nominal):
        return (abs(value - param.nominal), abs(value), index)
    return (math.inf, math.inf, index)


def _matching(rows: Sequence[_Row], fixed: dict[str, Any]) -> list[_Row]:
    return [r for r in rows if all(r.values[k] == v for k, v in fixed.items())]


def _slice(
    param: Parameter, params: Sequence[Parameter], rows: Sequence[_Row]
) -> tuple[list[_Row], dict[str, Any]]:
    """The cases along ``param`` with the other parameters fixed nearest their nominal.

    Returns the cases and the fixed values of the others (empty when there are none).
    The first combination of the others (in order of closeness to nominal) along which
    ``param`` takes at least two values is used; failing that, the nominal one.
    """
    others = [q for q in params if q.key != param.key]
    if not others:
        return list(rows), {}
    choices = [sorted(q.values, key=lambda v, q=q: _closeness(q, v)) for q in others]
    combos = sorted(
        itertools.product(*(range(len(c)) for c in choices)), key=lambda idx: (sum(idx), idx)
    )
    first: tuple[list[_Row], dict[str, Any]] | None = None
    for idx in combos[:5000]:
        fixed = {q.key: choices[i][j] for i, (q, j) in enumerate(zip(others, idx, strict=True))}
        cases = _matching(rows, fixed)
        if first is None:
            first = (cases, fixed)
        if len({r.values[param.key] for r in cases}) >= 2:
            return cases, fixed
    assert first is not None
    return first


def _fixed_text(params: Sequence[Parameter], fixed: dict[str, Any]) -> str:
    if not fixed:
        return "no other parameter varied"
    by_key = {p.key: p for p in params}
    parts = []
    for key, value in fixed.items():
        p = by_key[key]
        tag = "nominal" if value == p.nominal else "closest to nominal in the grid"
        parts.append(f"{p.name} = {p.format(value)} ({tag})")
    return ", ".join(parts)
