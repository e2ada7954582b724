"""Which mismatch degrades the ranked metrics most: :func:`rank_parameters`.

*Ranking* (grid studies, one at a time): along P's slice (:mod:`.rows`), the degradation
of a metric at each value of P is ``(metric - reference) / reference`` in %, the reference
being the slice's own case at P's nominal value (the nominal case on the nominal slice).
An unstable case, or an ok case whose metric is NaN (never settled), counts as an
unbounded degradation. Parameters are sorted by their worst degradation over the range,
unbounded first (ties broken by how many cases were unbounded, then by the worst finite
degradation); when P's nominal value is not on the slice, the reference is the nominal
case and the report says so. *Monte Carlo* studies (and grids crossed with one):
Spearman's rank correlation of the metric with the parameter's value (``rho``) and with
its distance from nominal (``rho_d``, for effects where both signs hurt), over all
non-failed cases (unstable and NaN counted as worse than every finite value), sorted by
``max(|rho|, |rho_d|)``; with the least-squares slope over the ok, finite cases against
whichever ranked it, as a linear sensitivity. Categorical parameters are not ranked
there. Failed cases say nothing about control performance and are left out.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from studies.metrics import METRIC_UNITS
from studies.mismatch.report._format import _is_number
from studies.mismatch.report.parameters import Parameter, study_parameters
from studies.mismatch.report.rows import _fixed_text, _Row, _rows, _slice
from studies.mismatch.spec import StudySpec

#: The metrics the ranking orders the mismatches by.
RANKED_METRICS: tuple[str, ...] = ("residual_vibration_m", "settling_time_s")


def _badness(row: _Row, metric: str) -> float:
    """The metric, with unstable and NaN (never settled) as +inf; NaN for failed."""
    if row.status == "failed":
        return math.nan
    if row.status == "unstable":
        return math.inf
    value = row.metric(metric)
    return math.inf if math.isnan(value) else value


def _rankdata(x: np.ndarray) -> np.ndarray:
    """Ranks 1..n with ties averaged (inf ranks above every finite value)."""
    order = np.argsort(x, kind="stable")
    ranks = np.empty(len(x))
    sorted_x = x[order]
    i = 0
    while i < len(x):
        j = i
        while j + 1 < len(x) and sorted_x[j + 1] == sorted_x[i]:
            j += 1
        ranks[order[i : j + 1]] = 0.5 * (i + j) + 1.0
        i = j + 1
    return ranks


def _spearman(x: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """Spearman's rho and its two-sided p-value (t approximation); NaN if undefined."""
    n = len(x)
    if n < 3:
        return math.nan, math.nan
    rx, ry = _rankdata(x), _rankdata(y)
    if np.ptp(rx) == 0 or np.ptp(ry) == 0:
        return math.nan, math.nan
    rx, ry = rx - rx.mean(), ry - ry.mean()
    rho = float(np.sum(rx * ry) / math.sqrt(float(np.sum(rx**2) * np.sum(ry**2))))
    rho = max(-1.0, min(1.0, rho))
    if abs(rho) >= 1.0:
        return rho, 0.0
    from scipy.stats import t as student_t

    t_stat = rho * math.sqrt((n - 2) / (1.0 - rho**2))
    return rho, float(2.0 * student_t.sf(abs(t_stat), n - 2))


_RANK_COLUMNS = (
    "metric",
    "rank",
    "parameter",
    "key",
    "method",
    "slice",
    "reference",
    "reference_case",
    "worst_value",
    "worst_status",
    "worst_at",
    "worst_degradation_percent",
    "unstable_on_slice",
    "not_settled_on_slice",
    "cases",
    "spearman_rho",
    "p_value",
    "spearman_rho_distance",
    "p_value_distance",
    "score",
    "dependence",
    "linear_slope",
    "slope_unit",
)


def rank_parameters(spec: StudySpec, results: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """Rank the varied parameters by how much they degrade :data:`RANKED_METRICS`.

    Parameters
    ----------
    spec : StudySpec
        The study.
    results : sequence of dict
        Its case results.

    Returns
    -------
    list of dict
        One row per (metric, parameter), grouped by metric, best rank (most degrading)
        first; keys as the columns of ``ranking.csv``. ``worst_degradation_percent`` is
        ``inf`` when a case on the slice was unstable or never settled, NaN when there is
        nothing to compare. See the module docstring for the method.
    """
    rows = _rows(spec, results)
    params = study_parameters(spec, results)
    out: list[dict[str, Any]] = []
    for metric in RANKED_METRICS:
        if spec.monte_carlo:
            entries = [_rank_spearman(p, rows, metric) for p in params]
            entries.sort(key=lambda e: -e["score"] if not math.isnan(e["score"]) else 1.0)
        else:
            entries = [_rank_one_at_a_time(p, params, rows, metric) for p in params]
            entries.sort(key=_degradation_key)
        for rank, entry in enumerate(entries, start=1):
            out.append({"rank": rank, **entry})
    return [{c: e.get(c, "") for c in _RANK_COLUMNS} for e in out]


def _degradation_key(entry: dict[str, Any]) -> tuple[float, float, float, float]:
    """Sort key: unbounded first (more unbounded cases first), then by worst degradation."""
    worst = entry["worst_degradation_percent"]
    if math.isnan(worst):
        return (1.0, 0.0, 0.0, 0.0)  # nothing to compare: last
    if worst == math.inf:
        unbounded = entry["unstable_on_slice"] + entry["not_settled_on_slice"]
        return (0.0, -1.0, -float(unbounded), -entry["_finite_worst"])
    return (0.0, 0.0, 0.0, -worst)


def _rank_one_at_a_time(
    param: Parameter, params: Sequence[Parameter], rows: Sequence[_Row], metric: str
) -> dict[str, Any]:
    cases, fixed = _slice(param, params, rows)
    at_nominal = [r for r in cases if r.values[param.key] == param.nominal]
    reference_row = next((r for r in at_nominal if r.is_nominal), None) or next(
        iter(at_nominal), None
    )
    reference_text = "slice case at the nominal value"
    if reference_row is not None and reference_row.is_nominal:
        reference_text = "nominal case"
    if reference_row is None:
        reference_row = next((r for r in rows if r.is_nominal), None)
        reference_text = "nominal case, off the slice (includes the others' offset)"
    entry: dict[str, Any] = {
        "metric": metric,
        "parameter": param.name,
        "key": param.key,
        "method": "one-at-a-time",
        "slice": _fixed_text(params, fixed),
        "reference_case": reference_text,
        "reference": math.nan,
        "worst_value": math.nan,
        "worst_at": "",
        "worst_degradation_percent": math.nan,
        "unstable_on_slice": sum(r.status == "unstable" for r in cases),
        "not_settled_on_slice": sum(
            r.status == "ok" and math.isnan(r.metric(metric)) for r in cases
        ),
        "cases": len(cases),
        "_finite_worst": -math.inf,
    }
    if reference_row is None or reference_row.status != "ok":
        return entry
    reference = reference_row.metric(metric)
    entry["reference"] = reference
    if not (math.isfinite(reference) and reference > 0):
        return entry
    worst, worst_row, finite_worst = -math.inf, None, -math.inf
    for row in cases:
        if row.values[param.key] == param.nominal:
            continue
        bad = _badness(row, metric)
        if math.isnan(bad):
            continue
        degradation = (bad - reference) / reference * 100.0 if math.isfinite(bad) else math.inf
        if math.isfinite(degradation):
            finite_worst = max(finite_worst, degradation)
        if degradation > worst:
            worst, worst_row = degradation, row
    if worst_row is None:
        return entry
    worst_status = worst_row.status
    if worst_status == "ok" and math.isnan(worst_row.metric(metric)):
        worst_status = "never settled" if metric == "settling_time_s" else "NaN"
    entry.update(
        worst_status=worst_status,
        worst_value=_badness(worst_row, metric),
        worst_at=param.format(worst_row.values[param.key]),
        worst_degradation_percent=worst,
        _finite_worst=finite_worst,
    )
    return entry


def _rank_spearman(param: Parameter, rows: Sequence[_Row], metric: str) -> dict[str, Any]:
    """Spearman's rho of the metric against the value and against its distance to nominal."""
    entry: dict[str, Any] = {
        "metric": metric,
        "parameter": param.name,
        "key": param.key,
        "method": "spearman",
        "unstable_on_slice": sum(r.status == "unstable" for r in rows),
        "not_settled_on_slice": sum(
            r.status == "ok" and math.isnan(r.metric(metric)) for r in rows
        ),
        "spearman_rho": math.nan,
        "p_value": math.nan,
        "spearman_rho_distance": math.nan,
        "p_value_distance": math.nan,
        "score": math.nan,
        "dependence": "",
        "linear_slope": math.nan,
        "slope_unit": "",
        "cases": 0,
    }
    if not param.ordered:
        entry["method"] = "spearman (n/a: categorical)"
        return entry
    used = [r for r in rows if not math.isnan(_badness(r, metric))]
    entry["cases"] = len(used)
    if not used:
        return entry
    x = np.array([float(r.values[param.key]) for r in used])
    nominal = float(param.nominal) if _is_number(param.nominal) else float(np.median(x))
    distance = np.abs(x - nominal)
    y = np.array([_badness(r, metric) for r in used])
    rho, p = _spearman(x, y)
    rho_d, p_d = _spearman(distance, y)
    entry.update(spearman_rho=rho, p_value=p, spearman_rho_distance=rho_d, p_value_distance=p_d)
    candidates = [(abs(v), name) for v, name in ((rho, "value"), (rho_d, "distance"))]
    candidates = [c for c in candidates if not math.isnan(c[0])]
    if not candidates:
        return entry
    score, dependence = max(candidates)
    entry.update(score=score, dependence=dependence)
    against = x if dependence == "value" else distance
    finite = np.isfinite(y)
    if finite.sum() >= 3 and np.ptp(against[finite]) > 0:
        slope = float(np.polyfit(param.display(1.0) * against[finite], y[finite], 1)[0])
        unit = METRIC_UNITS.get(metric, "")
        per = param.unit or "unit"
        entry["linear_slope"] = slope
        entry["slope_unit"] = (
            f"{unit} per {per}" if dependence == "value" else f"{unit} per {per} from nominal"
        )
    return entry
