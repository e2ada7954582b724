"""Where the stable region ends along each varied parameter: :func:`stability_boundaries`.

*Stability boundary* (grid): along P's slice (:mod:`.rows`), from P's nominal value
outwards, the largest interval of tested values over which every case was ok, and the
first value on each side that was not (unstable or failed: a failed case counts only as
the end of a stable interval). Categorical parameters list the values that were ok and
those that were not. Monte Carlo: the unstable samples closest to nominal on each side
(a marginal statement: the other parameters vary too).
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from typing import Any

from studies.mismatch.report._format import _is_number
from studies.mismatch.report.parameters import Parameter, study_parameters
from studies.mismatch.report.rows import _fixed_text, _Row, _rows, _slice
from studies.mismatch.spec import StudySpec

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
