"""What the report concludes from the results table: slices, ranking, stability boundary.

Each method is stated once, in :data:`METHODS` (the report prints the same text). Status:
``ok`` (completed, not diverging), ``unstable`` (a divergence criterion of
:mod:`studies.mismatch.case` held) or ``failed`` (the plant or controller raised); failed
cases say nothing about control performance and are left out of rankings (they end a
stable interval only). *Best* and *worst* (:func:`best_and_worst`): the ok cases with the
smallest and the largest residual vibration.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd
from scipy.stats import spearmanr

from studies.metrics import METRICS
from studies.mismatch.report.parameters import Parameter

__all__ = [
    "METHODS",
    "badness",
    "best_and_worst",
    "case_slice",
    "closest",
    "matching",
    "pretty",
    "rank_parameters",
    "ranked_metrics",
    "slice_text",
    "stability_boundaries",
]

_STABILITY_COLUMNS = (
    "parameter", "key", "method", "slice", "nominal", "ok_from", "ok_to",
    "first_not_ok_below", "below_status", "first_not_ok_above", "above_status",
    "tested_min", "tested_max", "ok_values", "not_ok_values", "boundary_found", "text",
)  # fmt: skip


def ranked_metrics() -> tuple[str, ...]:
    """The metrics the ranking orders the mismatches by (``Metric.ranked``, in its order:
    the residual vibration, then the settling time)."""
    return METRICS.by_role("ranked")

_SLICE = (
    "along each parameter with the other varied parameters at their nominal values (or, "
    "when that slice holds fewer than two of its values, the closest grid values to "
    "nominal, named in the slice column)"
)
#: The methods, as the report states them.
METHODS = {
    "one-at-a-time": f"Method: one parameter at a time, {_SLICE}: the degradation of the "
    "metric at each tested value is (metric - reference) / reference, the reference being "
    "the case at the parameter's nominal value on that slice (the nominal case off the "
    "slice when that value is not on it, as noted). An unstable case, or a metric of NaN "
    "(never settled), is an unbounded degradation (inf). The worst degradation over the "
    "parameter's range ranks it; ties between unbounded ones are broken by how many cases "
    "were unbounded, then by the worst finite degradation. Negative values: the parameter "
    "only improved the metric.",
    "spearman": "Method: Spearman's rank correlation between the metric and each parameter, "
    "over every case that did not fail; unstable cases and NaN metrics (never settled) "
    "count as worse than every finite value. Two correlations per parameter: with its "
    "value (rho, a one-sided effect: e.g. underestimating hurts) and with its distance "
    "from nominal (rho_d, |value - nominal|: both signs hurt). Parameters are sorted by the "
    "larger of |rho| and |rho_d|; the slope is the least-squares line of the metric, over "
    "the ok cases with a finite metric, against whichever of the two ranked it. "
    "Categorical parameters are not ranked.",
    "slice": f"Method: {_SLICE}, starting at the nominal value and going outwards, the "
    "interval of tested values over which every case was ok, and the first value on each "
    "side that was not (unstable, or failed). The true boundary lies between that value "
    "and the last ok one; the grid's spacing bounds its precision. Categorical parameters: "
    "the values that were ok and those that were not.",
    "monte carlo (marginal)": "Method: Monte Carlo, marginal: for each parameter, the "
    "unstable samples closest to the nominal value on each side, and the span of the ok "
    "samples; the other parameters vary at the same time.",
}


def _py(value: Any) -> Any:
    """A numpy scalar as the Python value it holds."""
    return value.item() if isinstance(value, np.generic) else value


def badness(table: pd.DataFrame, metric: str) -> pd.Series:
    """The metric with unstable cases and NaN (never settled) as +inf; failed: NaN."""
    values = (
        table[metric].astype(float).fillna(math.inf).where(table.status != "unstable", math.inf)
    )
    return values.where(table.status != "failed", math.nan)


def _never_settled(table: pd.DataFrame, metric: str) -> int:
    return int(((table.status == "ok") & table[metric].isna()).sum())


def matching(table: pd.DataFrame, fixed: dict[str, Any]) -> pd.DataFrame:
    """The cases whose columns equal ``fixed`` (key -> value)."""
    mask = np.ones(len(table), dtype=bool)
    for key, value in fixed.items():
        mask &= (table[key] == value).fillna(False).to_numpy(dtype=bool)
    return table[mask]


def closest(param: Parameter) -> list[Any]:
    """The parameter's values: nominal first, then the closest (then the smallest, then as
    listed)."""

    def key(value: Any) -> tuple[float, float, int]:
        if value == param.nominal:
            return (0.0, 0.0, 0)
        if param.kind != "categorical" and isinstance(param.nominal, int | float):
            return (abs(value - param.nominal), abs(value), param.values.index(value))
        return (math.inf, math.inf, param.values.index(value))

    return sorted(param.values, key=key)


def case_slice(
    param: Parameter, params: Sequence[Parameter], table: pd.DataFrame
) -> tuple[pd.DataFrame, dict[str, Any]]:
    """The cases along ``param`` with the other parameters fixed nearest their nominal,
    and the values they are fixed at: of the combinations of the others along which
    ``param`` takes two values or more, the closest to nominal (by the sum, then the
    sequence, of their ranks in :func:`closest`); failing that, the nominal one."""
    others = [q.key for q in params if q.key != param.key]
    if not others:
        return table, {}
    rank = {q.key: {v: i for i, v in enumerate(closest(q))} for q in params}
    best: tuple[Any, ...] | None = None
    for values, group in table.groupby(others, sort=False, dropna=False):
        idx = tuple(rank[k].get(v, 10**9) for k, v in zip(others, values, strict=True))
        if group[param.key].nunique() >= 2 and (best is None or (sum(idx), idx) < best[0]):
            best = ((sum(idx), idx), group, dict(zip(others, map(_py, values), strict=True)))
    if best is not None:
        return best[1], best[2]
    fixed = {q.key: closest(q)[0] for q in params if q.key != param.key}
    return matching(table, fixed), fixed


def slice_text(params: Sequence[Parameter], fixed: dict[str, Any]) -> str:
    """``"J_h error = 0 % (nominal)"``: the others' values along a slice."""
    by_key = {p.key: p for p in params}
    return (
        ", ".join(
            f"{by_key[k].name} = {by_key[k].format(v)} "
            + ("(nominal)" if v == by_key[k].nominal else "(closest to nominal in the grid)")
            for k, v in fixed.items()
        )
        or "no other parameter varied"
    )


def pretty(row: pd.Series, params: Sequence[Parameter]) -> str:
    """A case's varied values with names and units, or ``"nominal"``."""
    if bool(row["nominal"]) or not params:
        return "nominal"
    return ", ".join(f"{p.name} {p.format(row[p.key])}" for p in params)


def best_and_worst(
    table: pd.DataFrame, metric: str = "residual_vibration_m"
) -> tuple[pd.Series | None, pd.Series | None]:
    """The ok cases with the smallest and the largest finite ``metric`` (default the
    residual vibration)."""
    rv = table.loc[table.status == "ok", metric].astype(float)
    rv = rv[np.isfinite(rv)]
    return (None, None) if rv.empty else (table.loc[rv.idxmin()], table.loc[rv.idxmax()])


# ---------------------------------------------------------------------------- ranking
def rank_parameters(
    table: pd.DataFrame,
    study: dict[str, Any],
    params: Sequence[Parameter],
    metrics: Sequence[str] | None = None,
) -> pd.DataFrame:
    """One row per (metric, parameter) of ``metrics`` (default :func:`ranked_metrics`),
    grouped by metric, the
    most degrading first (``ranking.csv``), by :data:`METHODS` ``"spearman"`` (Monte Carlo)
    or ``"one-at-a-time"`` (grids). ``worst_degradation_percent`` is inf when a case on the
    slice was unstable or never settled, NaN when there is nothing to compare."""
    out: list[dict[str, Any]] = []
    for metric in (ranked_metrics() if metrics is None else metrics) if len(table) else ():
        if study["monte_carlo"]:
            entries = [_rank_spearman(p, table, metric) for p in params]
            entries.sort(key=lambda e: -e["score"] if e["score"] == e["score"] else 1.0)
        else:
            entries = [_rank_one_at_a_time(p, params, table, metric) for p in params]
            entries.sort(key=lambda e: e.pop("_key"))
        out += [{"metric": metric, "rank": i, **e} for i, e in enumerate(entries, start=1)]
    return pd.DataFrame(out, columns=None if out else ["metric", "rank", "parameter", "key"])


def _rank_one_at_a_time(
    param: Parameter, params: Sequence[Parameter], table: pd.DataFrame, metric: str
) -> dict[str, Any]:
    cases, fixed = case_slice(param, params, table)
    at_nominal = cases[cases[param.key] == param.nominal]
    flagged = at_nominal[at_nominal.nominal.astype(bool)]
    if len(at_nominal):
        ref = (flagged if len(flagged) else at_nominal).iloc[0]
        ref_case = "nominal case" if len(flagged) else "slice case at the nominal value"
    else:
        nominal = table[table.nominal.astype(bool)]
        ref = nominal.iloc[0] if len(nominal) else None
        ref_case = "nominal case, off the slice (includes the others' offset)"
    entry: dict[str, Any] = {
        "parameter": param.name, "key": param.key, "method": "one-at-a-time",
        "slice": slice_text(params, fixed), "reference": math.nan,
        "reference_case": ref_case, "worst_value": math.nan, "worst_status": "", "worst_at": "",
        "worst_degradation_percent": math.nan,
        "unstable_on_slice": int((cases.status == "unstable").sum()),
        "not_settled_on_slice": _never_settled(cases, metric), "cases": len(cases),
        "_key": (1.0, 0.0, 0.0, 0.0),  # nothing to compare: last
    }  # fmt: skip
    reference = float(ref[metric]) if ref is not None and ref["status"] == "ok" else math.nan
    entry["reference"] = reference
    others = cases[cases[param.key] != param.nominal]
    bad = badness(others, metric).dropna()
    if not (math.isfinite(reference) and reference > 0) or bad.empty:
        return entry
    degradation = (bad - reference) / reference * 100.0
    i = degradation.idxmax()
    status = str(others.at[i, "status"])
    if status == "ok" and math.isnan(others.at[i, metric]):
        status = "never settled" if metric == "settling_time_s" else "NaN"
    worst = float(degradation[i])
    finite = degradation[np.isfinite(degradation)]
    unbounded = entry["unstable_on_slice"] + entry["not_settled_on_slice"]
    if worst == math.inf:  # unbounded first, more unbounded cases first
        key = (0.0, -1.0, -float(unbounded), -float(finite.max()) if len(finite) else math.inf)
    else:
        key = (0.0, 0.0, 0.0, -worst)
    entry.update(worst_status=status, worst_value=float(bad[i]), worst_degradation_percent=worst,
                 worst_at=param.format(others.at[i, param.key]), _key=key)  # fmt: skip
    return entry


def _spearman(x: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    # constant: no correlation (equality, not np.ptp: a key at inf in every draw, such as
    # a slew rate the sweeps vary and the draws do not, has an undefined range)
    if len(x) < 3 or np.all(x == x[0]) or np.all(y == y[0]):
        return math.nan, math.nan
    result = spearmanr(x, y)
    return float(result.statistic), float(result.pvalue)


def _rank_spearman(param: Parameter, table: pd.DataFrame, metric: str) -> dict[str, Any]:
    bad = badness(table, metric)
    used = bad.notna() & param.ordered
    entry: dict[str, Any] = {
        "parameter": param.name, "key": param.key,
        "method": "spearman" if param.ordered else "spearman (n/a: categorical)",
        "unstable_on_slice": int((table.status == "unstable").sum()),
        "not_settled_on_slice": _never_settled(table, metric), "cases": int(used.sum()),
        "spearman_rho": math.nan, "p_value": math.nan, "spearman_rho_distance": math.nan,
        "p_value_distance": math.nan, "score": math.nan, "dependence": "",
        "linear_slope": math.nan, "slope_unit": "",
    }  # fmt: skip
    if not used.any():
        return entry
    x = table.loc[used, param.key].astype(float).to_numpy()
    y = bad[used].to_numpy()
    distance = np.abs(
        x - (param.nominal if isinstance(param.nominal, int | float) else np.median(x))
    )
    (rho, p), (rho_d, p_d) = _spearman(x, y), _spearman(distance, y)
    entry.update(spearman_rho=rho, p_value=p, spearman_rho_distance=rho_d, p_value_distance=p_d)
    candidates = [(abs(v), n) for v, n in ((rho, "value"), (rho_d, "distance")) if v == v]
    if not candidates:
        return entry
    entry["score"], entry["dependence"] = max(candidates)
    against = x if entry["dependence"] == "value" else distance
    finite = np.isfinite(y)
    if finite.sum() >= 3 and np.ptp(against[finite]) > 0:
        per = (param.unit or "unit") + ("" if entry["dependence"] == "value" else " from nominal")
        entry["linear_slope"] = float(
            np.polyfit(param.display(1.0) * against[finite], y[finite], 1)[0]
        )
        entry["slope_unit"] = f"{METRICS[metric].unit} per {per}"
    return entry


# ---------------------------------------------------------------------------- stability
def stability_boundaries(
    table: pd.DataFrame, study: dict[str, Any], params: Sequence[Parameter]
) -> pd.DataFrame:
    """One row per varied parameter (``stability.csv``), by :data:`METHODS` ``"slice"``
    (grids) or ``"monte carlo (marginal)"``: the ok interval around the nominal value
    (``ok_from``, ``ok_to``) and the first value on each side that was not ok
    (``first_not_ok_below`` / ``_above`` with their statuses), in case units (relative
    errors as fractions), None where there is none; ``text`` says it in a sentence."""
    boundary = _boundary_sampled if study["monte_carlo"] else _boundary_slice
    rows = [boundary(p, params, table) for p in params if len(table)]
    return pd.DataFrame(rows, columns=_STABILITY_COLUMNS, dtype=object)  # values as given


def _boundary_slice(
    param: Parameter, params: Sequence[Parameter], table: pd.DataFrame
) -> dict[str, Any]:
    cases, fixed = case_slice(param, params, table)
    entry: dict[str, Any] = {"parameter": param.name, "key": param.key, "method": "slice",
                             "slice": slice_text(params, fixed), "nominal": param.nominal,
                             "boundary_found": bool((cases.status != "ok").any())}  # fmt: skip
    # A value is ok only if every case with it is; unstable outranks failed.
    severity = cases.status.map({"ok": 0, "failed": 1, "unstable": 2}).astype(int)
    status = {_py(v): ("ok", "failed", "unstable")[s]
              for v, s in severity.groupby(cases[param.key]).max().items()}  # fmt: skip
    name = param.name + (f" ({entry['slice']})" if fixed else "")
    ok = [v for v in param.values if status.get(v) == "ok"]
    bad = [v for v in param.values if status.get(v, "ok") != "ok"]
    entry["ok_values"] = "; ".join(map(param.format, ok))
    entry["not_ok_values"] = "; ".join(map(param.format, bad))
    nominal = param.nominal if param.ordered else None
    if not status:
        entry["text"] = f"{param.name}: no completed case along this parameter."
    elif not param.ordered:
        entry["text"] = f"{name}: " + (
            f"ok for {entry['ok_values'] or 'no value'}; "
            + "; ".join(f"{status[v]} for {param.format(v)}" for v in bad) + "."
            if bad else "every tested value was ok."
        )  # fmt: skip
    elif status.get(nominal, "ok") != "ok":
        entry["text"] = (f"{name}: the case at the nominal value "
                         f"{param.format(nominal, signed=False)} is itself {status[nominal]}; "
                         f"ok values: {entry['ok_values'] or 'none'}.")  # fmt: skip
    else:
        tested = sorted(status)
        entry.update(tested_min=tested[0], tested_max=tested[-1])
        ok_seen = [nominal] if nominal in status else []
        first: dict[str, Any] = {}
        for side, values in (("below", [v for v in reversed(tested) if v < nominal]),
                             ("above", [v for v in tested if v > nominal])):  # fmt: skip
            first[side] = next((v for v in values if status[v] != "ok"), None)
            ok_seen += values[: values.index(first[side])] if first[side] is not None else values
            entry[f"first_not_ok_{side}"] = first[side]
            entry[f"{side}_status"] = status.get(first[side])
        untested = "" if nominal in status else " (the nominal value itself is not on this slice)"
        if not ok_seen:
            entry["text"] = (f"{name}: no ok case next to the nominal value{untested}; not ok "
                             f"at {entry['not_ok_values']}.")  # fmt: skip
            return entry
        entry["ok_from"], entry["ok_to"] = min(ok_seen), max(ok_seen)
        span = f"from {param.format(min(ok_seen))} to {param.format(max(ok_seen))}"
        sides = [
            f"{status[v]} at {param.format(v)} ({s})" for s, v in first.items() if v is not None
        ]
        entry["text"] = (f"{name}: every case ok {span}{untested}; first not ok: "
                         + ", ".join(sides) + "." if sides else
                         f"{name}: every case ok over the whole tested range {span}{untested}; "
                         "no stability boundary inside it.")  # fmt: skip
    return entry


def _boundary_sampled(
    param: Parameter, params: Sequence[Parameter], table: pd.DataFrame
) -> dict[str, Any]:
    unstable = table.status == "unstable"
    entry: dict[str, Any] = {
        "parameter": param.name, "key": param.key, "method": "monte carlo (marginal)",
        "slice": "all cases (other parameters vary too)", "nominal": param.nominal,
        "boundary_found": bool(unstable.any()),
    }  # fmt: skip
    if not param.ordered:
        counts = table.groupby([param.key, "status"], observed=True).size()
        entry["text"] = f"{param.name}: " + "; ".join(
            f"{param.format(v)}: {n} {s}" for (v, s), n in counts.items())  # fmt: skip
        return entry
    values = table[param.key]
    ok = sorted(values[table.status == "ok"].tolist())
    bad = sorted(values[unstable].tolist())
    nominal = param.nominal if isinstance(param.nominal, int | float) else 0.0
    below, above = [v for v in bad if v < nominal][-1:], [v for v in bad if v >= nominal][:1]
    entry.update(tested_min=_py(values.min()), tested_max=_py(values.max()),
                 ok_from=ok[0] if ok else None, ok_to=ok[-1] if ok else None,
                 first_not_ok_below=below[0] if below else None,
                 below_status="unstable" if below else None,
                 first_not_ok_above=above[0] if above else None,
                 above_status="unstable" if above else None)  # fmt: skip
    span = f"{param.format(ok[0])} to {param.format(ok[-1])}" if ok else "none"
    entry["text"] = (
        f"{param.name}: {len(bad)} unstable samples, the closest to nominal at "
        f"{' and '.join(map(param.format, below + above))}; ok samples spanned {span} (other "
        "parameters vary too)." if bad else f"{param.name}: no unstable sample; ok samples "
        f"spanned {span}."
    )  # fmt: skip
    return entry
