"""The report of a mismatch study: tables, CSV, figures, ranking, stability boundary, summary.

:func:`write_report` turns a study's results into ``report.md`` in the study's results
folder, with everything it refers to beside it::

    results/<study>/report.md        the report (relative links to everything below)
    results/<study>/cases.csv        every case: its varied values, status, all metrics
    results/<study>/ranking.csv      which mismatch degrades each ranked metric most
    results/<study>/stability.csv    the stability boundary along each varied parameter
    results/<study>/figures/*.png    sensitivity plots, heat maps, best/nominal/worst runs
    results/<study>/summary.rrd      Rerun recording: best, nominal and worst runs

Definitions used throughout (and stated in the report's text):

* Status: ``ok`` (completed and not diverging), ``unstable`` (a divergence criterion of
  :mod:`studies.mismatch.case` held) or ``failed`` (the plant or controller raised).
  Failed cases say nothing about control performance; they are counted and listed, and
  left out of rankings and boundaries except as the end of a stable interval.
* The *nominal values* of the varied parameters are those of the study's base case
  (relative errors: 0). The *nominal slice* of a parameter P is the set of cases whose
  other varied parameters are at their nominal values. When that slice holds fewer than
  two values of P (a grid without the nominal value of another parameter), the closest
  grid values to nominal are used instead, and the report says which.
* *Ranking* (grid studies, one at a time): along P's slice, the degradation of a metric
  at each value of P is ``(metric - reference) / reference`` in %, the reference being the
  slice's own case at P's nominal value (the nominal case on the nominal slice). An
  unstable case, or an ok case whose metric is NaN (never settled), counts as an
  unbounded degradation. Parameters are sorted by their worst degradation over the range,
  unbounded first (ties broken by how many cases were unbounded, then by the worst
  finite degradation); when P's nominal value is not on the slice, the reference is the
  nominal case and the report says so. *Monte Carlo* studies (and grids crossed with
  one): Spearman's rank correlation of the metric with the parameter's value (``rho``)
  and with its distance from nominal (``rho_d``, for effects where both signs hurt), over
  all non-failed cases (unstable and NaN counted as worse than every finite value),
  sorted by ``max(|rho|, |rho_d|)``; with the least-squares slope over the ok, finite
  cases against whichever ranked it, as a linear sensitivity. Categorical parameters are
  not ranked there.
* *Stability boundary* (grid): along P's slice, from P's nominal value outwards, the
  largest interval of tested values over which every case was ok, and the first value on
  each side that was not (unstable or failed). Categorical parameters list the values that
  were ok and those that were not. Monte Carlo: the unstable samples closest to nominal on
  each side (a marginal statement: the other parameters vary too).
* *Best* and *worst* cases: the ok cases with the smallest and the largest residual
  vibration (``residual_vibration_m``, RMS tip deflection over the last second). They are
  re-run (a case is a pure function of its configuration) for ``summary.rrd``, whose runs
  are named ``best``, ``nominal`` and ``worst`` (one key part each: the recording colours
  runs by their last key part, so ``best/mpc`` etc. would all get the MPC colour); a
  re-run whose residual vibration differs from the stored one by more than 1e-6
  (relative) is noted in the report.
* A grid point equal to the nominal configuration shares its ``case_id``; the report
  lists each distinct case once.
"""

from __future__ import annotations

import csv
import itertools
import json
import logging
import math
import re
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

from studies.metrics import METRIC_UNITS
from studies.mismatch.case import build_case, run_case
from studies.mismatch.case import case_id as config_case_id
from studies.mismatch.spec import StudySpec

__all__ = [
    "RANKED_METRICS",
    "Parameter",
    "rank_parameters",
    "stability_boundaries",
    "study_parameters",
    "write_report",
]

_log = logging.getLogger(__name__)

#: The metrics the ranking orders the mismatches by.
RANKED_METRICS: tuple[str, ...] = ("residual_vibration_m", "settling_time_s")
#: Metrics shown in the case table besides the study's own report metrics.
_TABLE_EXTRA: tuple[str, ...] = ("rise_time_s", "overshoot_percent", "peak_v_m_V", "peak_v_p_V")
_STATUSES: tuple[str, ...] = ("ok", "unstable", "failed")

_METRIC_NAMES: dict[str, str] = {
    "rise_time_s": "rise time",
    "settling_time_s": "settling time",
    "overshoot_percent": "overshoot",
    "steady_state_error_rad": "steady-state error",
    "peak_tip_deflection_m": "peak tip deflection",
    "rms_tip_deflection_m": "RMS tip deflection",
    "residual_vibration_m": "residual vibration",
    "peak_v_m_V": "peak v_m",
    "peak_v_p_V": "peak v_p",
    "effort_v_m_V2s": "v_m effort",
    "effort_v_p_V2s": "v_p effort",
    "bound_violations": "bound violations",
    "clip_count": "clipped steps",
    "qp_time_median_us": "median QP time",
    "qp_time_p99_us": "99th percentile QP time",
    "qp_time_max_us": "max QP time",
    "solver_failures": "QP failures",
    "completed": "completed",
}
#: Metric unit -> (display unit, factor): lengths are shown in mm.
_DISPLAY_UNITS: dict[str, tuple[str, float]] = {"m": ("mm", 1e3)}

_ERROR_NAMES: dict[str, str] = {
    "bending_stiffness": "EI error",
    "beam_density": "beam density error",
    "hub_inertia": "J_h error",
    "hub_friction": "B_m error",
    "torque_constant": "k_u error",
    "encoder_gain": "encoder gain error",
    "damping_ratio": "damping ratio error",
    "actuator_coefficient": "actuator coefficient error",
    "sensor_coefficient": "sensor coefficient error",
}
#: Dotted key -> (readable name, unit).
_KEY_NAMES: dict[str, tuple[str, str]] = {
    "predictor.n_modes": ("predictor modes", ""),
    "predictor.coupling": ("predictor coupling (E1)", ""),
    "predictor.damping": ("predictor damping model (G7)", ""),
    "predictor.tip_mass": ("tip mass assumed by the predictor", "kg"),
    "truth.tip_mass": ("tip mass on the truth", "kg"),
    "truth.damping_ratio": ("truth damping ratio", ""),
    "plant": ("truth plant", ""),
    "process_modes": ("modes of the reduced truth", ""),
    "fem_elements": ("FEM elements", ""),
    "controller.kind": ("controller", ""),
    "controller.Ts": ("sample time Ts", "s"),
    "controller.p": ("prediction horizon p", "samples"),
    "controller.m": ("control horizon m", "samples"),
    "controller.output_weights": ("output weights", ""),
    "controller.move_weights": ("move weights", ""),
    "manoeuvre.set_point_deg": ("set point", "deg"),
    "manoeuvre.duration": ("duration", "s"),
    "manoeuvre.move_time": ("move time", "s"),
    "manoeuvre.noise_std": ("sensor noise std [v_theta, v_oc]", "V"),
    "manoeuvre.seed": ("noise seed", ""),
}

_MISSING = object()


# ---------------------------------------------------------------------------- parameters
@dataclass(frozen=True)
class Parameter:
    """One varied parameter of a study, as the report treats it.

    Attributes
    ----------
    key : str
        The dotted case key, e.g. ``"predictor.errors.bending_stiffness"``.
    name : str
        Readable name, e.g. ``"EI error"``.
    unit : str
        Unit of the displayed value (``"%"`` for relative errors, shown times 100).
    kind : str
        ``"continuous"`` (numbers with a non-integer among them: a numeric axis),
        ``"ordinal"`` (integers: ordered categories) or ``"categorical"`` (anything else:
        categories in the order the study lists them).
    values : tuple
        Distinct values over the cases (sorted unless categorical), in case units.
    nominal : Any
        The base case's value (relative errors: 0.0).
    relative : bool
        A relative error (``predictor.errors.*``), displayed in %.
    sampled : bool
        Drawn by the Monte Carlo block (not a grid key).
    """

    key: str
    name: str
    unit: str
    kind: str
    values: tuple[Any, ...]
    nominal: Any
    relative: bool
    sampled: bool

    @property
    def ordered(self) -> bool:
        """Values have an order (continuous or ordinal)."""
        return self.kind != "categorical"

    @property
    def axis_label(self) -> str:
        """Axis label with unit."""
        return f"{self.name} ({self.unit})" if self.unit else self.name

    def display(self, value: Any) -> float:
        """A numeric value in display units (times 100 for relative errors)."""
        return float(value) * (100.0 if self.relative else 1.0)

    def format(self, value: Any, signed: bool = True) -> str:
        """A value as text with its unit, e.g. ``"-40 %"``, ``"0.5 s"``, ``"paper"``."""
        if not _is_number(value):
            return _short(value)
        if self.relative:
            text = f"{self.display(value):+.3g}" if signed and value != 0 else f"{value * 100:.3g}"
            return f"{text} %"
        return f"{_short(value)} {self.unit}".strip() if self.unit else _short(value)

    def position(self, value: Any) -> float:
        """Position on a plot axis: the display value, or the category index."""
        if self.kind == "continuous":
            return self.display(value)
        return float(self.values.index(value))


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


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _hashable(value: Any) -> Any:
    if isinstance(value, list | tuple):
        return tuple(_hashable(v) for v in value)
    if isinstance(value, dict):
        return json.dumps(value, sort_keys=True)
    return value


def _short(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, tuple):
        return "[" + ", ".join(_short(v) for v in value) + "]"
    return str(value)


def _get_path(config: dict[str, Any], dotted: str) -> Any:
    node: Any = config
    for part in dotted.split("."):
        if not isinstance(node, dict) or part not in node:
            return _MISSING
        node = node[part]
    return node


@cache
def _paper_rig() -> Any:
    from fem_plant.rig import RigSpec

    return RigSpec.paper()


def _value_of(config: dict[str, Any], key: str) -> Any:
    """A varied key's value in a case configuration (defaults filled in)."""
    value = _get_path(config, key)
    if value is not _MISSING:
        return _hashable(value)
    parts = key.split(".")
    if parts[:2] == ["predictor", "errors"]:
        return 0.0
    if parts[0] == "truth" and len(parts) > 1:
        try:
            node: Any = _paper_rig().replace(**config.get("truth", {}))
        except (TypeError, ValueError):
            node = _paper_rig()
        for part in parts[1:]:
            node = getattr(node, part, None)
        return _hashable(node)
    return None


def _name_unit(key: str) -> tuple[str, str, bool]:
    parts = key.split(".")
    if parts[:2] == ["predictor", "errors"] and len(parts) == 3:
        return _ERROR_NAMES.get(parts[2], f"{parts[2]} error"), "%", True
    name, unit = _KEY_NAMES.get(key, (key, ""))
    return name, unit, False


def study_parameters(spec: StudySpec, results: Sequence[dict[str, Any]]) -> list[Parameter]:
    """The study's varied parameters with their values over ``results``.

    Parameters
    ----------
    spec : StudySpec
        The study.
    results : sequence of dict
        Case results (:func:`studies.mismatch.run_case`), each with its ``config``.

    Returns
    -------
    list of Parameter
        In the order of ``spec.varied_keys`` (grid first).
    """
    params = []
    for key in spec.varied_keys:
        nominal = _value_of(spec.base, key)
        found: list[Any] = []
        listed = [_hashable(v) for v in spec.grid.get(key, [])]
        observed = [_value_of(r.get("config", {}), key) for r in results]
        for value in [*listed, *observed]:
            if value not in found:
                found.append(value)
        if not found:
            found = [nominal]
        if all(_is_number(v) for v in found):
            kind = "ordinal" if all(isinstance(v, int) for v in found) else "continuous"
            found.sort()
        else:
            kind = "categorical"
        name, unit, relative = _name_unit(key)
        params.append(
            Parameter(
                key=key,
                name=name,
                unit=unit,
                kind=kind,
                values=tuple(found),
                nominal=nominal,
                relative=relative,
                sampled=key not in spec.grid,
            )
        )
    return params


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


# ---------------------------------------------------------------------------- slices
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


# ---------------------------------------------------------------------------- ranking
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


# ---------------------------------------------------------------------------- stability
_STABILITY_COLUMNS = (
    "parameter",
    "key",
    "method",
    "slice",
    "nominal",
    "ok_from",
    "ok_to",
    "first_not_ok_below",
    "below_status",
    "first_not_ok_above",
    "above_status",
    "tested_min",
    "tested_max",
    "ok_values",
    "not_ok_values",
    "boundary_found",
    "text",
)


def stability_boundaries(
    spec: StudySpec, results: Sequence[dict[str, Any]]
) -> list[dict[str, Any]]:
    """The stable interval along each varied parameter and where it ends.

    Parameters
    ----------
    spec : StudySpec
        The study.
    results : sequence of dict
        Its case results.

    Returns
    -------
    list of dict
        One per varied parameter (keys as the columns of ``stability.csv``); values in
        case units (relative errors as fractions), None where there is none;
        ``boundary_found`` is True when a case along the parameter was not ok; ``text``
        states the result in a sentence. See the module docstring for the method.
    """
    rows = _rows(spec, results)
    params = study_parameters(spec, results)
    out = []
    for param in params:
        if spec.monte_carlo:
            entry = _boundary_sampled(param, rows)
        else:
            entry = _boundary_slice(param, params, rows)
        out.append({c: entry.get(c) for c in _STABILITY_COLUMNS})
    return out


def _boundary_slice(
    param: Parameter, params: Sequence[Parameter], rows: Sequence[_Row]
) -> dict[str, Any]:
    cases, fixed = _slice(param, params, rows)
    where = _fixed_text(params, fixed)
    entry: dict[str, Any] = {
        "parameter": param.name,
        "key": param.key,
        "method": "slice",
        "slice": where,
        "nominal": param.nominal,
        "boundary_found": any(r.status != "ok" for r in cases),
    }
    status: dict[Any, str] = {}  # a value is ok only if every case with it is
    for row in cases:
        value = row.values[param.key]
        seen = status.get(value, "ok")
        if row.status == "unstable" or seen == "unstable":
            status[value] = "unstable"
        elif row.status == "failed" or seen == "failed":
            status[value] = "failed"
        else:
            status[value] = "ok"
    if not status:
        entry["text"] = f"{param.name}: no completed case along this parameter."
        return entry
    ok_values = [v for v in param.values if status.get(v) == "ok"]
    bad_values = [v for v in param.values if v in status and status[v] != "ok"]
    entry["ok_values"] = "; ".join(param.format(v) for v in ok_values)
    entry["not_ok_values"] = "; ".join(param.format(v) for v in bad_values)
    context = "" if not fixed else f" ({where})"
    if not param.ordered:
        if bad_values:
            entry["text"] = (
                f"{param.name}{context}: ok for {entry['ok_values'] or 'no value'}; "
                + "; ".join(f"{status[v]} for {param.format(v)}" for v in bad_values)
                + "."
            )
        else:
            entry["text"] = f"{param.name}{context}: every tested value was ok."
        return entry
    tested = sorted(status)
    entry["tested_min"], entry["tested_max"] = tested[0], tested[-1]
    nominal = param.nominal if _is_number(param.nominal) else tested[0]
    below = [v for v in tested if v < nominal]
    above = [v for v in tested if v > nominal]
    if nominal in status and status[nominal] != "ok":
        entry["text"] = (
            f"{param.name}{context}: the case at the nominal value "
            f"{param.format(nominal, signed=False)} is itself {status[nominal]}; ok values: "
            f"{entry['ok_values'] or 'none'}."
        )
        return entry
    ok_seen = [nominal] if nominal in status else []
    first_below = first_above = None
    for v in reversed(below):
        if status[v] != "ok":
            first_below = v
            break
        ok_seen.append(v)
    for v in above:
        if status[v] != "ok":
            first_above = v
            break
        ok_seen.append(v)
    ok_lo = min(ok_seen) if ok_seen else None
    ok_hi = max(ok_seen) if ok_seen else None
    entry.update(
        ok_from=ok_lo,
        ok_to=ok_hi,
        first_not_ok_below=first_below,
        below_status=status.get(first_below) if first_below is not None else None,
        first_not_ok_above=first_above,
        above_status=status.get(first_above) if first_above is not None else None,
    )
    untested = "" if nominal in status else " (the nominal value itself is not on this slice)"
    if ok_lo is None:
        entry["text"] = (
            f"{param.name}{context}: no ok case next to the nominal value{untested}; not ok at "
            f"{entry['not_ok_values']}."
        )
        return entry
    sides = []
    for side, value in (("below", first_below), ("above", first_above)):
        if value is not None:
            sides.append(f"{status[value]} at {param.format(value)} ({side})")
    span = f"from {param.format(ok_lo)} to {param.format(ok_hi)}"
    if sides:
        entry["text"] = (
            f"{param.name}{context}: every case ok {span}{untested}; first not ok: "
            + ", ".join(sides)
            + "."
        )
    else:
        entry["text"] = (
            f"{param.name}{context}: every case ok over the whole tested range {span}"
            f"{untested}; no stability boundary inside it."
        )
    return entry


def _boundary_sampled(param: Parameter, rows: Sequence[_Row]) -> dict[str, Any]:
    entry: dict[str, Any] = {
        "parameter": param.name,
        "key": param.key,
        "method": "monte carlo (marginal)",
        "slice": "all cases (other parameters vary too)",
        "nominal": param.nominal,
        "boundary_found": any(r.status == "unstable" for r in rows),
    }
    if not param.ordered:
        counts = Counter((r.values[param.key], r.status) for r in rows)
        entry["text"] = f"{param.name}: " + "; ".join(
            f"{param.format(v)}: {n} {s}" for (v, s), n in sorted(counts.items(), key=str)
        )
        return entry
    ok = sorted(r.values[param.key] for r in rows if r.status == "ok")
    bad = sorted(r.values[param.key] for r in rows if r.status == "unstable")
    values = sorted(r.values[param.key] for r in rows)
    if values:
        entry["tested_min"], entry["tested_max"] = values[0], values[-1]
    if ok:
        entry["ok_from"], entry["ok_to"] = ok[0], ok[-1]
    nominal = param.nominal if _is_number(param.nominal) else 0.0
    below = [v for v in bad if v < nominal]
    above = [v for v in bad if v >= nominal]
    entry["first_not_ok_below"] = below[-1] if below else None
    entry["below_status"] = "unstable" if below else None
    entry["first_not_ok_above"] = above[0] if above else None
    entry["above_status"] = "unstable" if above else None
    span = f"{param.format(ok[0])} to {param.format(ok[-1])}" if ok else "none"
    if bad:
        near = [
            param.format(v)
            for v in (entry["first_not_ok_below"], entry["first_not_ok_above"])
            if v is not None
        ]
        entry["text"] = (
            f"{param.name}: {len(bad)} unstable samples, the closest to nominal at "
            f"{' and '.join(near)}; ok samples spanned {span} (other parameters vary too)."
        )
    else:
        entry["text"] = f"{param.name}: no unstable sample; ok samples spanned {span}."
    return entry


# ---------------------------------------------------------------------------- formatting
def _metric_label(metric: str) -> tuple[str, str, float]:
    """(readable name, display unit, factor from SI) of a metric."""
    unit = METRIC_UNITS.get(metric, "")
    shown, factor = _DISPLAY_UNITS.get(unit, (unit, 1.0))
    return _METRIC_NAMES.get(metric, metric), shown, factor


def _metric_header(metric: str) -> str:
    name, unit, _ = _metric_label(metric)
    return f"{name} ({unit})" if unit and unit != "bool" else name


def _fmt(value: Any, digits: int = 4) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "NaN"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return f"{value:.{digits}g}"
    return str(value)


def _fmt_metric(row: _Row, metric: str) -> str:
    value = row.metrics.get(metric)
    if value is None:
        return ""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return _fmt(value)
    _, _, factor = _metric_label(metric)
    return _fmt(float(value) * factor if factor != 1.0 else value)


def _ratio(value: float) -> str:
    """A positive ratio: 3 significant digits, whole numbers from 1000 on."""
    return f"{value:.0f}" if value >= 1e3 else f"{value:.3g}"


def _pct(value: float) -> str:
    """A signed percentage: ``+1902 %``, ``+44 %``, ``-3.2 %``, ``inf``."""
    if math.isnan(value):
        return "n/a"
    if math.isinf(value):
        return "unbounded (inf)" if value > 0 else "-inf"
    if value >= 900:
        return f"{value:+.0f} % (x{_ratio(1 + value / 100)})"
    return f"{value:+.0f} %" if abs(value) >= 100 else f"{value:+.3g} %"


def _md_cell(text: Any) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def _md_table(header: Sequence[str], rows: Sequence[Sequence[Any]]) -> list[str]:
    lines = ["| " + " | ".join(_md_cell(h) for h in header) + " |"]
    lines.append("|" + "|".join("---" for _ in header) + "|")
    lines += ["| " + " | ".join(_md_cell(c) for c in row) + " |" for row in rows]
    return lines


def _csv_value(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return str(value)
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, tuple | list | dict):
        return json.dumps(value)
    return str(value)


def _write_csv(path: Path, header: Sequence[str], rows: Sequence[Sequence[Any]]) -> None:
    with path.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(header)
        for row in rows:
            writer.writerow([_csv_value(v) for v in row])


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9]+", "_", text).strip("_")


def _all_metric_names(rows: Sequence[_Row]) -> list[str]:
    extra = sorted({k for r in rows for k in r.metrics} - set(METRIC_UNITS))
    return [*METRIC_UNITS, *extra]


# ---------------------------------------------------------------------------- figures
def _figure(n_axes: int, width: float = 7.0, height: float = 2.6) -> tuple[Any, list[Any]]:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, 0.6 + height * n_axes), layout="constrained")
    axes = fig.subplots(n_axes, 1, squeeze=False)[:, 0]
    return fig, list(axes)


def _use_log(values: Sequence[float]) -> bool:
    finite = [v for v in values if math.isfinite(v)]
    return bool(finite) and min(finite) > 0 and max(finite) / min(finite) > 30.0


def _set_category_ticks(ax: Any, param: Parameter) -> None:
    if param.kind != "continuous":
        ax.set_xticks(range(len(param.values)))
        ax.set_xticklabels([param.format(v, signed=False) for v in param.values])
        ax.set_xlim(-0.5, len(param.values) - 0.5)


def _mark_outside(ax: Any, rows: Sequence[_Row], param: Parameter, metric: str) -> list[str]:
    """Unstable, failed and never-settled cases as markers along the top of the axes."""
    trans = ax.get_xaxis_transform()
    used = []
    styles = (
        ("unstable", "x", "tab:red", "unstable"),
        ("failed", "s", "black", "failed"),
    )
    for status, marker, colour, label in styles:
        xs = [param.position(r.values[param.key]) for r in rows if r.status == status]
        if xs:
            ax.scatter(
                xs,
                [1.04] * len(xs),
                transform=trans,
                marker=marker,
                color=colour,
                label=label,
                zorder=5,
                clip_on=False,
            )
            used.append(label)
    xs = [
        param.position(r.values[param.key])
        for r in rows
        if r.status == "ok" and math.isnan(r.metric(metric))
    ]
    if xs:
        ax.scatter(
            xs,
            [1.04] * len(xs),
            transform=trans,
            marker="^",
            facecolor="none",
            edgecolor="tab:purple",
            label="ok, metric NaN (never settled)",
            zorder=5,
            clip_on=False,
        )
        used.append("nan")
    return used


def _sensitivity_figure(
    spec: StudySpec,
    param: Parameter,
    params: Sequence[Parameter],
    rows: Sequence[_Row],
    metrics: Sequence[str],
    path: Path,
) -> str:
    """Each metric vs ``param``; returns a one-line description of what is drawn."""
    fig, axes = _figure(len(metrics))
    others = [q for q in params if q.key != param.key]
    line_param: Parameter | None = None
    fixed: dict[str, Any] = {}
    if spec.monte_carlo or not others:
        groups: list[tuple[str, list[_Row]]] = [("cases", list(rows))]
        what = "every case" if spec.monte_carlo else "one line"
    else:
        grid_others = [q for q in others if not q.sampled]
        line_param = grid_others[0] if grid_others else others[0]
        rest = [q for q in others if q.key != line_param.key]
        fixed = {q.key: min(q.values, key=lambda v, q=q: _closeness(q, v)) for q in rest}
        base = _matching(rows, fixed)
        groups = []
        for value in line_param.values:
            members = [r for r in base if r.values[line_param.key] == value]
            if members:
                tag = " (nominal)" if value == line_param.nominal else ""
                groups.append((f"{line_param.name} = {line_param.format(value)}{tag}", members))
        what = f"one line per value of {line_param.name}"
        if fixed:
            what += f", {_fixed_text(params, fixed)}"
    from matplotlib import colormaps

    cmap = colormaps["viridis"]
    for ax, metric in zip(axes, metrics, strict=True):
        name, unit, factor = _metric_label(metric)
        shown: list[float] = []
        for g, (label, members) in enumerate(groups):
            ok = [r for r in members if r.status == "ok" and math.isfinite(r.metric(metric))]
            pts: dict[float, float] = {}
            for r in ok:
                pts.setdefault(param.position(r.values[param.key]), r.metric(metric) * factor)
            xs = sorted(pts)
            ys = [pts[x] for x in xs]
            shown += ys
            colour = cmap(g / max(len(groups) - 1, 1)) if len(groups) > 1 else "tab:blue"
            if spec.monte_carlo:
                ax.scatter(xs, ys, s=14, color=colour, label="ok cases")
            else:
                ax.plot(xs, ys, "o-", color=colour, label=label, ms=4)
        _mark_outside(
            ax, rows if spec.monte_carlo else [r for _, m in groups for r in m], param, metric
        )
        nominal = next((r for r in rows if r.is_nominal), None)
        if (
            nominal is not None
            and nominal.status == "ok"
            and math.isfinite(nominal.metric(metric))
            and nominal.values[param.key] in param.values
        ):
            ax.scatter(
                [param.position(nominal.values[param.key])],
                [nominal.metric(metric) * factor],
                marker="*",
                s=150,
                color="tab:orange",
                edgecolor="black",
                zorder=6,
                label="nominal case",
            )
            shown.append(nominal.metric(metric) * factor)
        if _use_log(shown):
            ax.set_yscale("log")
        ax.set_ylabel(f"{name} ({unit})" if unit else name)
        ax.grid(True, alpha=0.3)
        _set_category_ticks(ax, param)
    axes[-1].set_xlabel(param.axis_label)
    handles, labels = axes[0].get_legend_handles_labels()
    if handles:
        uniq = dict(zip(labels, handles, strict=True))
        axes[0].legend(uniq.values(), uniq.keys(), fontsize=7, loc="best")
    fig.suptitle(f"{spec.name}: metrics vs {param.name}")
    fig.savefig(path, dpi=110)
    return what


_LABEL_BOX = {"facecolor": "white", "edgecolor": "none", "alpha": 0.85, "pad": 1.5}


def _heatmap_figure(
    spec: StudySpec,
    px: Parameter,
    py: Parameter,
    rows: Sequence[_Row],
    metric: str,
    path: Path,
) -> None:
    from matplotlib.colors import LogNorm, Normalize
    from matplotlib.figure import Figure
    from matplotlib.patches import Rectangle

    name, unit, factor = _metric_label(metric)
    nx, ny = len(px.values), len(py.values)
    grid = np.full((ny, nx), np.nan)
    cell: dict[tuple[int, int], _Row] = {}
    for r in rows:
        i, j = py.values.index(r.values[py.key]), px.values.index(r.values[px.key])
        cell.setdefault((i, j), r)
    for (i, j), r in cell.items():
        if r.status == "ok" and math.isfinite(r.metric(metric)):
            grid[i, j] = r.metric(metric) * factor
    finite = grid[np.isfinite(grid)]
    fig = Figure(figsize=(1.6 + 0.9 * nx + 1.5, 1.4 + 0.6 * ny + 0.8), layout="constrained")
    ax = fig.subplots()
    if finite.size and _use_log(list(finite)):
        norm: Any = LogNorm(vmin=float(finite.min()), vmax=float(finite.max()))
    elif finite.size:
        lo, hi = float(finite.min()), float(finite.max())
        norm = Normalize(vmin=lo, vmax=hi if hi > lo else lo + 1.0)
    else:
        norm = Normalize(0.0, 1.0)
    image = ax.imshow(
        np.ma.masked_invalid(grid), origin="lower", aspect="auto", cmap="viridis", norm=norm
    )
    for i, j in itertools.product(range(ny), range(nx)):
        if (i, j) not in cell:
            ax.text(j, i, "not run", ha="center", va="center", fontsize=7, color="grey")
    for (i, j), r in cell.items():
        text, colour = "", "white"
        if r.status != "ok":
            ax.add_patch(
                Rectangle(
                    (j - 0.5, i - 0.5),
                    1,
                    1,
                    facecolor="lightgrey",
                    edgecolor="tab:red",
                    hatch="xx",
                    lw=0,
                )
            )
            text, colour = r.status, "tab:red" if r.status == "unstable" else "black"
        elif not math.isfinite(r.metric(metric)):
            ax.add_patch(
                Rectangle(
                    (j - 0.5, i - 0.5),
                    1,
                    1,
                    facecolor="white",
                    edgecolor="tab:purple",
                    hatch="//",
                    lw=0,
                )
            )
            text, colour = "NaN", "tab:purple"
        elif nx * ny <= 150:
            value = grid[i, j]
            text = _fmt(float(value), 3)
            colour = "black" if norm(value) > 0.6 else "white"
        if r.is_nominal:
            text = f"{text}\n(nominal)"
        if text:
            box = None if r.status == "ok" and math.isfinite(r.metric(metric)) else _LABEL_BOX
            ax.text(j, i, text, ha="center", va="center", fontsize=7, color=colour, bbox=box)
    ax.set_xticks(range(nx))
    ax.set_xticklabels([px.format(v, signed=False) for v in px.values])
    ax.set_yticks(range(ny))
    ax.set_yticklabels([py.format(v, signed=False) for v in py.values])
    ax.set_xlabel(px.axis_label)
    ax.set_ylabel(py.axis_label)
    fig.colorbar(image, ax=ax, label=f"{name} ({unit})" if unit else name)
    ax.set_title(f"{spec.name}: {name}; hatched: unstable / failed / NaN", fontsize=9)
    fig.savefig(path, dpi=110)


def _ellipsis(text: str, width: int) -> str:
    return text if len(text) <= width else text[: width - 3] + "..."


def _runs_figure(runs: dict[str, Any], path: Path) -> None:
    fig, axes = _figure(4, height=1.9)
    series = (
        ("theta", float(np.degrees(1.0)), "hub angle θ (deg)"),
        ("tip_deflection", 1e3, "tip deflection w(L) (mm)"),
        ("v_m", 1.0, "motor voltage v_m (V)"),
        ("v_p", 1.0, "actuator voltage v_p (V)"),
    )
    colours = {"best": "tab:green", "nominal": "tab:blue", "worst": "tab:red"}
    styles = {"best": "--", "nominal": "-", "worst": "-"}
    for ax, (signal, scale, label) in zip(axes, series, strict=True):
        for role, (case_label, traj) in runs.items():
            if signal in traj.signals:
                ax.plot(
                    traj.time,
                    np.asarray(traj.signals[signal]) * scale,
                    lw=1.2,
                    color=colours.get(role),
                    ls=styles.get(role, "-"),
                    label=_ellipsis(f"{role}: {case_label}", 70),
                )
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("time t (s)")
    axes[0].legend(fontsize=7)
    fig.suptitle("best, nominal and worst cases (by residual vibration)")
    fig.savefig(path, dpi=110)


# ---------------------------------------------------------------------------- summary runs
def _best_worst(rows: Sequence[_Row]) -> tuple[_Row | None, _Row | None]:
    ranked = [
        r for r in rows if r.status == "ok" and math.isfinite(r.metric("residual_vibration_m"))
    ]
    if not ranked:
        return None, None
    best = min(ranked, key=lambda r: r.metric("residual_vibration_m"))
    worst = max(ranked, key=lambda r: r.metric("residual_vibration_m"))
    return best, worst


def _summary_runs(
    roles: dict[str, _Row], out: Path, figures: Path, do_recording: bool
) -> dict[str, Any]:
    """Re-run the summary cases; write the recording and the time-history figure."""
    info: dict[str, Any] = {"rrd": None, "figure": None, "notes": [], "rerun": {}}
    if not roles:
        info["notes"].append("no case to re-run (no completed case and no nominal result)")
        return info
    if not do_recording:
        info["notes"].append("the summary recording was not requested (recording=False)")
        return info
    trajectories: dict[str, Any] = {}
    reruns: dict[str, tuple[dict[str, Any], Any]] = {}
    for role, row in roles.items():
        if row.case_id not in reruns:
            try:
                _log.info("re-running the %s case %s for the summary recording", role, row.case_id)
                reruns[row.case_id] = run_case(
                    row.config, return_trajectory=True, shape_interval=0.02
                )
            except Exception as exc:  # a report must not die on one re-run
                info["notes"].append(f"re-running the {role} case failed: {exc}")
                continue
        result, traj = reruns[row.case_id]
        stored, again = row.metric("residual_vibration_m"), math.nan
        if result.get("metrics"):
            again = float(result["metrics"].get("residual_vibration_m", math.nan))
        info["rerun"][role] = (stored, again, result.get("status"))
        if traj.time.size >= 2:
            trajectories[role] = (row.pretty, traj)
    if not trajectories:
        info["notes"].append("no re-run produced a trajectory to record")
        return info
    runs_figure = figures / "summary_runs.png"
    _runs_figure(trajectories, runs_figure)
    info["figure"] = runs_figure
    try:
        from studies.recording import write_recording

        first = next(iter(roles.values()))
        rig = build_case(first.config)["truth"]
        set_points = {roles[r].config["manoeuvre"]["set_point_deg"] for r in trajectories}
        set_point = math.radians(set_points.pop()) if len(set_points) == 1 else None
        # Run keys are the roles alone: write_recording colours runs by their last key part
        # ("mpc", "pi", ...), which would give all three the same colour.
        info["rrd"] = write_recording(
            out / "summary.rrd",
            {role: traj for role, (_, traj) in trajectories.items()},
            rig,
            set_point=set_point,
            recording_id=f"summary-{out.name}",
        )
    except Exception as exc:
        info["notes"].append(f"writing the summary recording failed: {type(exc).__name__}: {exc}")
    return info


# ---------------------------------------------------------------------------- the report
def _setup_lines(spec: StudySpec, n_cases: int) -> list[str]:
    base = spec.base
    pred, ctrl, man = base["predictor"], base["controller"], base["manoeuvre"]
    truth = (
        "the Exudyn FEM truth"
        if base["plant"] == "fem"
        else (f"the reduced {base['process_modes']}-mode linear truth")
    )
    if base["plant"] == "fem" and base.get("fem_elements"):
        truth += f" ({base['fem_elements']} elements)"
    ctrl_text = (
        f"MPC, Ts = {ctrl['Ts']} s, p = {ctrl['p']}, m = {ctrl['m']}"
        if ctrl["kind"] == "mpc"
        else f"PI (symmetric optimum), Ts = {ctrl['Ts']} s"
    )
    move = (
        "a set-point step"
        if not man["move_time"]
        else f"a quintic move over {man['move_time']} s (previewed)"
    )
    lines = [
        f"- Truth plant: {truth}"
        + (f", with changes {json.dumps(base['truth'])}" if base["truth"] else ""),
        f"- Predictor (nominal): {pred['n_modes']} mode(s), {pred['coupling']} coupling (E1), "
        f"{pred['damping']} damping (G7), assumed tip mass {pred['tip_mass']} kg"
        + (f", errors {json.dumps(pred['errors'])}" if pred["errors"] else ""),
        f"- Controller: {ctrl_text}",
        f"- Manoeuvre: {man['set_point_deg']} deg, {move}, {man['duration']} s simulated, "
        f"measurement noise std {man['noise_std']} V",
        f"- Cases: {n_cases} (the nominal case included)",
    ]
    return lines


def _varied_lines(spec: StudySpec, params: Sequence[Parameter]) -> list[str]:
    if not params:
        return ["Nothing varied: the study is its nominal case alone."]
    table = []
    dists = spec.monte_carlo.get("distributions", {})
    for p in params:
        if p.key in spec.grid:
            how = "grid: " + ", ".join(
                p.format(_hashable(v), signed=False) for v in spec.grid[p.key]
            )
        else:
            d = dists[p.key]
            scale = 100.0 if p.relative else 1.0
            u = f" {p.unit}" if p.unit else ""
            if d["kind"] == "normal":
                how = (
                    f"normal, mean {d.get('mean', 0.0) * scale:.3g}{u}, "
                    f"std {d['std'] * scale:.3g}{u}"
                )
            else:
                how = f"uniform on [{d['low'] * scale:.3g}, {d['high'] * scale:.3g}]{u}"
        table.append([f"{p.name} (`{p.key}`)", how, p.format(p.nominal, signed=False), p.kind])
    lines = _md_table(["parameter", "values", "nominal", "treated as"], table)
    if spec.grid:
        lines += ["", "Grid values are crossed (Cartesian product)."]
    if spec.monte_carlo:
        mc = spec.monte_carlo
        lines += [
            "",
            f"Monte Carlo: {mc['n_cases']} samples, seed {mc['seed']}"
            + (", crossed with the grid." if spec.grid else "."),
        ]
    return lines


def _reason_kind(reason: str) -> str:
    """A reason with its numbers taken out, to group cases that failed the same way."""
    reason = re.sub(r"^aborted at t = \S+ s: ", "", reason)
    return re.sub(r"[-+]?\d[\d.]*(?:[eE][-+]?\d+)?", "#", reason)


def _outcome_lines(rows: Sequence[_Row], missing: int) -> list[str]:
    counts = Counter(r.status for r in rows)
    lines = [
        f"- ok: {counts.get('ok', 0)}, unstable: {counts.get('unstable', 0)}, "
        f"failed: {counts.get('failed', 0)} (of {len(rows)} cases with a result)"
    ]
    if missing:
        lines.append(f"- {missing} case(s) of the study have no result yet (not run)")
    for status in ("unstable", "failed"):
        groups: dict[str, list[str]] = {}
        for r in rows:
            if r.status == status:
                reason = r.reason or "no reason recorded"
                groups.setdefault(_reason_kind(reason), []).append(reason)
        for examples in sorted(groups.values(), key=len, reverse=True):
            lines.append(f"- {status}, {len(examples)} case(s), e.g.: {examples[0][:200]}")
    not_settled = sum(r.status == "ok" and math.isnan(r.metric("settling_time_s")) for r in rows)
    if not_settled:
        lines.append(
            f"- {not_settled} ok case(s) never settled into the 2 % band (settling time NaN)"
        )
    return lines


def _case_table(
    rows: Sequence[_Row], params: Sequence[Parameter], metrics: Sequence[str]
) -> list[str]:
    header = ["#", "case", *[p.axis_label for p in params], "status"]
    header += [_metric_header(m) for m in metrics]
    table = []
    for r in rows:
        name = f"[{r.case_id}](cases/{r.case_id}.json)" + (" nominal" if r.is_nominal else "")
        cells = [r.index + 1, name, *[p.format(r.values[p.key]) for p in params], r.status]
        cells += [_fmt_metric(r, m) for m in metrics]
        table.append(cells)
    return _md_table(header, table)


def _ranking_lines(spec: StudySpec, ranking: Sequence[dict[str, Any]]) -> list[str]:
    if not ranking:
        return ["Nothing varied, nothing to rank."]
    if spec.monte_carlo:
        lines = [
            "Method: Spearman's rank correlation between the metric and each parameter, "
            "over every case that did not fail; unstable cases and NaN metrics (never "
            "settled) count as worse than every finite value. Two correlations per "
            "parameter: with its value (rho, a one-sided effect: e.g. underestimating hurts) "
            "and with its distance from nominal (rho_d, |value - nominal|: both signs hurt). "
            "Parameters are sorted by the larger of |rho| and |rho_d|; the slope is the "
            "least-squares line of the metric, over the ok cases with a finite metric, "
            "against whichever of the two ranked it. Categorical parameters are not ranked.",
            "",
        ]
        header = ["metric", "rank", "parameter", "rho (value)", "p", "rho_d (distance)", "p_d"]
        header += ["cases", "slope"]
        rows = []
        for e in ranking:
            _, unit, factor = _metric_label(e["metric"])
            slope = e["linear_slope"]
            slope_text = ""
            if isinstance(slope, float) and math.isfinite(slope):
                per = e["slope_unit"].split(" per ", 1)[-1]
                slope_text = f"{_fmt(slope * factor, 3)} {unit} per {per}"
            rows.append(
                [
                    _metric_header(e["metric"]),
                    e["rank"],
                    e["parameter"],
                    _fmt(e["spearman_rho"], 3),
                    _fmt(e["p_value"], 2),
                    _fmt(e["spearman_rho_distance"], 3),
                    _fmt(e["p_value_distance"], 2),
                    e["cases"],
                    slope_text,
                ]
            )
    else:
        lines = [
            "Method: one parameter at a time. Along each parameter, with the other varied "
            "parameters at their nominal values (or the closest grid values, named in the "
            "slice column), the degradation of the metric at each tested value is "
            "(metric - reference) / reference, the reference being the case at the "
            "parameter's nominal value on that slice. An unstable case, or a metric of NaN "
            "(never settled), is an unbounded degradation (inf). The worst degradation over "
            "the parameter's range ranks it; ties between unbounded ones are broken by how "
            "many cases were unbounded. Negative values: the parameter only improved the "
            "metric.",
            "",
        ]
        header = [
            "metric",
            "rank",
            "parameter",
            "worst degradation",
            "at",
            "reference",
            "worst value",
            "unstable / NaN / cases on slice",
            "slice",
        ]
        rows = []
        for e in ranking:
            _, _, factor = _metric_label(e["metric"])
            _, unit, _ = _metric_label(e["metric"])
            rows.append(
                [
                    _metric_header(e["metric"]),
                    e["rank"],
                    e["parameter"],
                    _pct(e["worst_degradation_percent"]),
                    e["worst_at"],
                    f"{_fmt(e['reference'] * factor)} {unit}"
                    + (
                        f" ({e['reference_case']})" if e["reference_case"] != "nominal case" else ""
                    ),
                    f"{_fmt(e['worst_value'] * factor)} {unit}"
                    if isinstance(e["worst_value"], float) and math.isfinite(e["worst_value"])
                    else e["worst_status"] or "n/a",
                    f"{e['unstable_on_slice']} / {e['not_settled_on_slice']} / {e['cases']}",
                    e["slice"],
                ]
            )
    return lines + _md_table(header, rows) + ["", "As CSV: [ranking.csv](ranking.csv)."]


def _findings(
    spec: StudySpec,
    rows: Sequence[_Row],
    params: Sequence[Parameter],
    ranking: Sequence[dict[str, Any]],
    boundaries: Sequence[dict[str, Any]],
    best: _Row | None,
    worst: _Row | None,
) -> str:
    base = spec.base
    counts = Counter(r.status for r in rows)
    ctrl = base["controller"]
    pred = base["predictor"]
    who = (
        f"the {pred['n_modes']}-mode MPC ({pred['coupling']} coupling, {pred['damping']} damping)"
        if ctrl["kind"] == "mpc"
        else "the PI controller"
    )
    truth = "FEM truth" if base["plant"] == "fem" else f"reduced {base['process_modes']}-mode truth"
    if "plant" in spec.varied_keys:
        truth = "reduced and FEM truths"
    out = [
        f"On the {truth}, {who} was run in {len(rows)} case(s): {counts.get('ok', 0)} ok, "
        f"{counts.get('unstable', 0)} unstable, {counts.get('failed', 0)} failed."
    ]
    if not rows:
        return "No case has a result; there is nothing to report."
    nominal = next((r for r in rows if r.is_nominal), None)
    rv = "residual_vibration_m"
    if nominal is None:
        out.append("The nominal case has no result.")
    elif nominal.status != "ok":
        out.append(f"The nominal case itself is {nominal.status} ({nominal.reason}).")
    else:
        settle = nominal.metric("settling_time_s")
        out.append(
            f"The nominal case settles in {_fmt(settle, 3)} s"
            + (" (it never settles)" if math.isnan(settle) else "")
            + f" with a residual vibration of {_fmt(nominal.metric(rv) * 1e3, 3)} mm and a peak "
            f"tip deflection of {_fmt(nominal.metric('peak_tip_deflection_m') * 1e3, 3)} mm."
        )
    if best is not None and worst is not None and best is not worst:
        text = (
            f"Over the ok cases the residual vibration ranges from "
            f"{_fmt(best.metric(rv) * 1e3, 3)} mm (best: {best.pretty}) to "
            f"{_fmt(worst.metric(rv) * 1e3, 3)} mm (worst: {worst.pretty})"
        )
        if nominal is not None and nominal.status == "ok" and nominal.metric(rv) > 0:
            ratio = worst.metric(rv) / nominal.metric(rv)
            text += f", {_ratio(ratio)} times the nominal"
        out.append(text + ".")
    for metric in RANKED_METRICS:
        entries = [e for e in ranking if e["metric"] == metric]
        if not entries:
            continue
        name = _METRIC_NAMES[metric]
        if spec.monte_carlo:
            e = entries[0]
            if not math.isnan(e["score"]):
                rho, pv = (
                    (e["spearman_rho"], e["p_value"])
                    if e["dependence"] == "value"
                    else (e["spearman_rho_distance"], e["p_value_distance"])
                )
                what = "" if e["dependence"] == "value" else " (its distance from nominal)"
                out.append(
                    f"The {name} correlates most with the {e['parameter']}{what}: Spearman "
                    f"rho = {rho:.2f}, p = {_fmt(pv, 2)}, n = {e['cases']}."
                )
            continue
        ranked = [e for e in entries if not math.isnan(e["worst_degradation_percent"])]
        if not ranked:
            continue
        worse = [e for e in ranked if e["worst_degradation_percent"] > 0]
        better = [e for e in ranked if e["worst_degradation_percent"] <= 0]
        parts = []
        for e in worse[:3]:
            worst_d = e["worst_degradation_percent"]
            if worst_d == math.inf:
                parts.append(f"the {e['parameter']} ({e['worst_status']} at {e['worst_at']})")
            else:
                parts.append(f"the {e['parameter']} ({_pct(worst_d)} at {e['worst_at']})")
        if parts:
            out.append(
                f"The {name} is degraded most by "
                + ", then ".join(parts)
                + " (worst over each parameter's range, one at a time)."
            )
        if better:
            names = ", ".join(f"the {e['parameter']}" for e in better)
            least = ", ".join(
                f"{_pct(e['worst_degradation_percent'])} at {e['worst_at']}" for e in better
            )
            out.append(
                f"No tested value of {names} made the {name} worse than at its nominal "
                f"value (smallest improvement: {least})."
            )
    found = [b for b in boundaries if b["boundary_found"]]
    by_key = {p.key: p for p in params}
    short = f"The {pred['n_modes']}-mode MPC" if ctrl["kind"] == "mpc" else "The PI controller"
    for b in found:
        p = by_key[b["key"]]
        if b["method"] != "slice" or not p.ordered or b["ok_from"] is None:
            out.append(b["text"])
            continue
        sides = [
            f"{b[f'{side}_status']} at {p.format(b[f'first_not_ok_{side}'])} ({side})"
            for side in ("below", "above")
            if b[f"first_not_ok_{side}"] is not None
        ]
        out.append(
            f"{short} stays stable for {p.name} from {p.format(b['ok_from'])} to "
            f"{p.format(b['ok_to'])} ({b['slice']}); first not ok: " + ", ".join(sides) + "."
        )
    if not found and params and counts.get("unstable", 0) == 0:
        out.append("No case was unstable: no stability boundary lies inside the tested ranges.")
    if params and counts.get("unstable", 0) and not spec.monte_carlo:
        on_slices = {r.case_id for p in params for r in _slice(p, params, rows)[0]}
        off = [r for r in rows if r.status == "unstable" and r.case_id not in on_slices]
        if off:
            listed = "; ".join(r.pretty for r in off[:5]) + ("; ..." if len(off) > 5 else "")
            out.append(
                f"{len(off)} unstable case(s) lie off the one-parameter slices, where "
                f"parameters combine: {listed}."
            )
    not_settled = sum(r.status == "ok" and math.isnan(r.metric("settling_time_s")) for r in rows)
    if not_settled:
        out.append(f"{not_settled} ok case(s) never settled into the 2 % band within the run.")
    if counts.get("failed", 0):
        out.append(f"{counts['failed']} case(s) failed (see Outcomes) and are excluded.")
    return " ".join(out)


def write_report(
    spec: StudySpec,
    results: list[dict[str, Any]],
    out_dir: str | Path,
    *,
    recording: bool = True,
) -> Path:
    """Write a study's report (``report.md``, CSV tables, figures, summary recording).

    Parameters
    ----------
    spec : StudySpec
        The study.
    results : list of dict
        Its case results (:func:`studies.mismatch.run_study`), normally one per case of
        ``spec.cases()``; cases without a result are counted as not run.
    out_dir : str or Path
        The study's results folder (``results/<study>/``); created if missing.
    recording : bool, default True
        Re-run the best, nominal and worst cases (:func:`run_case`, which reproduces them)
        and write ``summary.rrd`` and ``figures/summary_runs.png``.

    Returns
    -------
    Path
        The path of ``report.md``.

    Notes
    -----
    ``report.md`` holds, in order: the title and description; the setup (truth, nominal
    predictor, controller, manoeuvre); what varied (values or distributions, nominal
    values); the findings, a paragraph generated from the results with numbers; the
    outcomes (ok / unstable / failed counts, grouped reasons, never-settled count); the
    case table (varied values, status, the study's metrics plus rise time, overshoot and
    peak voltages, lengths in mm); sensitivity plots; heat maps (two-parameter grids);
    the ranking; the stability boundary; the best, nominal and worst cases with their
    time histories and the recording. The methods (slices, ranking, stability boundary,
    best and worst) are described in this module's docstring and in the report's text.
    Existing ``figures/*.png`` are replaced.
    """
    out = Path(out_dir)
    figures = out / "figures"
    figures.mkdir(parents=True, exist_ok=True)
    rows = _rows(spec, results)
    params = study_parameters(spec, results)
    spec_ids = {c.case_id for c in spec.cases()}
    missing = len(spec_ids - {r.case_id for r in rows})
    table_metrics = list(dict.fromkeys([*spec.metrics, *_TABLE_EXTRA]))

    # --- CSV
    all_metrics = _all_metric_names(rows)
    _write_csv(
        out / "cases.csv",
        ["case_id", "label", "status", "reason", *spec.varied_keys, "wall_time_s", *all_metrics],
        [
            [
                r.case_id,
                r.label,
                r.status,
                r.reason,
                *[r.values[k] for k in spec.varied_keys],
                r.wall_time_s,
                *[r.metrics.get(m) for m in all_metrics],
            ]
            for r in rows
        ],
    )
    ranking = rank_parameters(spec, results) if params and rows else []
    _write_csv(out / "ranking.csv", _RANK_COLUMNS, [[e[c] for c in _RANK_COLUMNS] for e in ranking])
    boundaries = stability_boundaries(spec, results) if params and rows else []
    _write_csv(
        out / "stability.csv",
        _STABILITY_COLUMNS,
        [[b[c] for c in _STABILITY_COLUMNS] for b in boundaries],
    )

    # --- figures
    for stale in figures.glob("*.png"):
        stale.unlink()
    sensitivity: list[tuple[Parameter, str, str]] = []
    plotted = [r for r in rows if r.metrics or r.status != "ok"]
    if params and any(r.metrics for r in rows):
        for p in params:
            path = figures / f"sensitivity_{_slug(p.key)}.png"
            what = _sensitivity_figure(spec, p, params, plotted, spec.metrics, path)
            sensitivity.append((p, f"figures/{path.name}", what))
    heatmaps: list[tuple[str, str]] = []
    if len(spec.grid) == 2 and not spec.monte_carlo and len(params) == 2 and rows:
        px, py = params
        if any(r.metrics for r in rows):
            for metric in spec.metrics:
                path = figures / f"heatmap_{metric}.png"
                _heatmap_figure(spec, px, py, rows, metric, path)
                heatmaps.append((metric, f"figures/{path.name}"))

    # --- best / nominal / worst
    best, worst = _best_worst(rows)
    nominal = next((r for r in rows if r.is_nominal), None)
    roles: dict[str, _Row] = {}
    if best is not None:
        roles["best"] = best
    if nominal is not None and nominal.status != "failed":
        roles["nominal"] = nominal
    if worst is not None:
        roles["worst"] = worst
    summary = _summary_runs(roles, out, figures, recording)

    # --- markdown
    md: list[str] = [f"# Mismatch study `{spec.name}`", ""]
    if spec.description:
        md += [spec.description.strip(), ""]
    md += ["## Setup", "", *_setup_lines(spec, len(spec_ids)), ""]
    md += ["## What varied", "", *_varied_lines(spec, params), ""]
    md += [
        "## Findings",
        "",
        _findings(spec, rows, params, ranking, boundaries, best, worst),
        "",
        "_This paragraph is generated from the results._",
        "",
    ]
    md += ["## Outcomes", "", *_outcome_lines(rows, missing), ""]
    md += [
        "Status: ok (completed, not diverging), unstable (a divergence criterion of "
        "`studies.mismatch.case` held: non-finite signal, hub run-away, tip deflection beyond "
        "0.3 L, a growing oscillation, or a sustained one above 1 % of L), failed (the plant "
        "or controller raised).",
        "",
    ]
    md += ["## Cases", ""]
    md += _case_table(rows, params, table_metrics) if rows else ["No results."]
    md += [
        "",
        "Metrics of unstable and failed cases are those of the run up to where it stopped. "
        "NaN: never reached (rise time) or never settled into the 2 % band (settling time). "
        "Residual vibration: RMS tip deflection over the last second; definitions in "
        "`studies.metrics`. Every case with all metrics: [cases.csv](cases.csv); one result "
        "file per case under `cases/`.",
        "",
    ]
    md += ["## Sensitivity", ""]
    if sensitivity:
        md += [
            "Each report metric against each varied parameter, ok cases only on the lines; "
            "unstable (red x), failed (black square) and never-settled (purple triangle) "
            "cases are marked just above each plot (at their parameter value); the star is "
            "the nominal case. "
            + (
                "Monte Carlo: every case, the other parameters varying too."
                if spec.monte_carlo
                else "Categorical parameters are drawn as evenly spaced categories."
            ),
            "",
        ]
        for p, rel, what in sensitivity:
            md += [f"### {p.name}", "", f"_{what}._", "", f"![{p.name}]({rel})", ""]
    else:
        md += ["No sensitivity plot: nothing varied, or no case produced metrics.", ""]
    if len(spec.grid) == 2 and not spec.monte_carlo:
        md += ["## Heat maps", ""]
        if heatmaps:
            md += [
                "Each report metric over the two-parameter grid (ok cases coloured; unstable "
                "and failed cells hatched and named; NaN: never settled).",
                "",
            ]
            for metric, rel in heatmaps:
                md += [f"![{_metric_header(metric)}]({rel})", ""]
        else:
            md += ["No heat map: no case produced metrics.", ""]
    elif len(spec.grid) > 2 or (len(spec.grid) == 2 and spec.monte_carlo):
        md += [
            "_Heat maps are drawn for two-parameter grids without Monte Carlo sampling only; "
            "this study's combinations are in the case table and cases.csv._",
            "",
        ]
    md += ["## Ranking: which mismatch costs most", "", *_ranking_lines(spec, ranking), ""]
    md += ["## Stability boundary", ""]
    if boundaries:
        md += [
            (
                "Method: Monte Carlo, marginal: for each parameter, the unstable samples "
                "closest to the nominal value on each side, and the span of the ok samples; "
                "the other parameters vary at the same time."
                if spec.monte_carlo
                else "Method: along each parameter with the others at nominal (or the closest "
                "grid values), starting at the nominal value and going outwards, the interval "
                "of tested values over which every case was ok, and the first value on each "
                "side that was not. The true boundary lies between that value and the last ok "
                "one; the grid's spacing bounds its precision."
            ),
            "",
        ]
        md += [f"- {b['text']}" for b in boundaries]
        md += ["", "As CSV: [stability.csv](stability.csv)."]
    else:
        md += ["Nothing varied: no boundary to look for."]
    md += ["", "## Best, nominal and worst cases", ""]
    md += [
        "Best and worst: the ok cases with the smallest and the largest residual vibration. "
        "They are re-run from their configurations (a case is a pure function of it) to "
        "record their trajectories.",
        "",
    ]
    role_rows = [
        [role, r.pretty, f"[{r.case_id}](cases/{r.case_id}.json)", r.status]
        + [_fmt_metric(r, m) for m in RANKED_METRICS]
        for role, r in roles.items()
    ]
    if role_rows:
        md += _md_table(
            ["role", "case", "id", "status", *[_metric_header(m) for m in RANKED_METRICS]],
            role_rows,
        )
        md.append("")
    for role, (stored, again, status) in summary["rerun"].items():
        if not (math.isfinite(stored) and math.isfinite(again)):
            continue
        if not math.isclose(stored, again, rel_tol=1e-6, abs_tol=1e-12):
            md.append(
                f"- Note: the re-run of the {role} case gave residual vibration "
                f"{again * 1e3:.4g} mm ({status}) against the stored {stored * 1e3:.4g} mm."
            )
    if summary["figure"] is not None:
        md += [f"![best, nominal and worst](figures/{summary['figure'].name})", ""]
    if summary["rrd"] is not None:
        md += [
            "Rerun recording of the three runs side by side: [summary.rrd](summary.rrd) "
            "(open with `rerun summary.rrd`; runs are named `best`, `nominal`, `worst`).",
            "",
        ]
    md += [f"- {note}" for note in summary["notes"]]
    report = out / "report.md"
    report.write_text("\n".join(md).rstrip() + "\n")
    _log.info("wrote %s", report)
    return report
