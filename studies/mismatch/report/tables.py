"""The report's tables: ``cases.csv``, ``ranking.csv``, ``stability.csv`` and markdown.

CSV values are written in full (floats by ``repr``, lists as JSON, None as empty); the
markdown tables (what varied, the cases, the ranking) show lengths in mm and numbers to
a few significant digits.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from studies.metrics import METRIC_UNITS
from studies.mismatch.report._format import (
    _fmt,
    _hashable,
    _md_table,
    _metric_header,
    _metric_label,
    _pct,
)
from studies.mismatch.report.parameters import Parameter
from studies.mismatch.report.ranking import _RANK_COLUMNS
from studies.mismatch.report.rows import _Row
from studies.mismatch.report.stability import _STABILITY_COLUMNS
from studies.mismatch.spec import StudySpec

#: Metrics shown in the case table besides the study's own report metrics.
_TABLE_EXTRA: tuple[str, ...] = ("rise_time_s", "overshoot_percent", "peak_v_m_V", "peak_v_p_V")


def _fmt_metric(row: _Row, metric: str) -> str:
    value = row.metrics.get(metric)
    if value is None:
        return ""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return _fmt(value)
    _, _, factor = _metric_label(metric)
    return _fmt(float(value) * factor if factor != 1.0 else value)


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


def _all_metric_names(rows: Sequence[_Row]) -> list[str]:
    extra = sorted({k for r in rows for k in r.metrics} - set(METRIC_UNITS))
    return [*METRIC_UNITS, *extra]


def _write_cases_csv(path: Path, spec: StudySpec, rows: Sequence[_Row]) -> None:
    """``cases.csv``: every case, its varied values, status, wall time and all metrics."""
    all_metrics = _all_metric_names(rows)
    _write_csv(
        path,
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


def _write_ranking_csv(path: Path, ranking: Sequence[dict[str, Any]]) -> None:
    """``ranking.csv``: the rows of :func:`rank_parameters`."""
    _write_csv(path, _RANK_COLUMNS, [[e[c] for c in _RANK_COLUMNS] for e in ranking])


def _write_stability_csv(path: Path, boundaries: Sequence[dict[str, Any]]) -> None:
    """``stability.csv``: the rows of :func:`stability_boundaries`."""
    _write_csv(
        path,
        _STABILITY_COLUMNS,
        [[b[c] for c in _STABILITY_COLUMNS] for b in boundaries],
    )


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
