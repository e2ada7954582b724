"""The report's comparison of designs: the MPC designed on the data sheet or on the
identified rig against the one designed on the exact truth (issue 23).

A study whose grid varies ``predictor.source`` (:data:`studies.predictor.SOURCES`) over
``"truth"`` and at least one other source gets a section that puts each design beside the
exact one at the same values of every other varied key: each report metric's relative
difference, and per design its largest over the grid ("within X % of the exact design").
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import pandas as pd

from studies.metrics import METRICS
from studies.mismatch.report.parameters import Parameter
from studies.mismatch.report.text import fmt, markdown_table, metric_header, metric_label

__all__ = ["SOURCE_KEY", "design_comparison"]

#: The key of the design's source.
SOURCE_KEY = "predictor.source"
#: How each source is named in the report.
_NAMES = {
    "truth": "the exact truth",
    "datasheet": "the data sheet",
    "identified": "the identified rig",
}


def design_comparison(
    table: pd.DataFrame, params: Sequence[Parameter], metrics: Sequence[str]
) -> list[str]:
    """Markdown lines of the section, or [] when ``predictor.source`` is not an axis with
    ``"truth"`` and another source.

    Parameters
    ----------
    table : DataFrame
        The study's results (one row per case; ``status`` and the metric columns).
    params : sequence of Parameter
        The varied parameters (``predictor.source`` among them).
    metrics : sequence of str
        The metrics compared (the report's).
    """
    source = next((p for p in params if p.key == SOURCE_KEY), None)
    if source is None or "truth" not in source.values or len(source.values) < 2:
        return []
    others = [p for p in params if p.key != SOURCE_KEY and not p.sampled]
    metrics = [m for m in metrics if m in table]
    designs = [s for s in source.values if s != "truth"]
    rows, worst = [], {d: dict.fromkeys(metrics, 0.0) for d in designs}
    broken: dict[str, int] = dict.fromkeys(designs, 0)
    grid = table[table[SOURCE_KEY].notna()]
    keys = [p.key for p in others]
    groups = grid.groupby(keys, dropna=False, sort=True) if keys else [((), grid)]
    for values, group in groups:
        values = values if isinstance(values, tuple) else (values,)
        exact = group[group[SOURCE_KEY] == "truth"]
        if exact.empty:
            continue
        ref = exact.iloc[0]
        if not group[SOURCE_KEY].isin(designs).any():
            continue  # the exact design alone (the nominal): nothing to compare
        for design in designs:
            mine = group[group[SOURCE_KEY] == design]
            if mine.empty:
                continue
            row = mine.iloc[0]
            cells = []
            for m in metrics:
                diff = _relative(row[m], ref[m])
                if diff is None:
                    cells.append(_fmt(row[m], m))
                    continue
                worst[design][m] = max(worst[design][m], abs(diff))
                cells.append(f"{_fmt(row[m], m)} ({diff:+.1f} %)")
            if row["status"] != "ok":
                broken[design] += 1
            rows.append([*(p.format(v) for p, v in zip(others, values, strict=True)),
                         _NAMES.get(design, design), row["status"], *cells])  # fmt: skip
        rows.append([*(p.format(v) for p, v in zip(others, values, strict=True)),
                     _NAMES["truth"], ref["status"],
                     *(_fmt(ref[m], m) for m in metrics)])  # fmt: skip
    if not rows:
        return []
    lines = [
        "Each design beside the one on the exact truth at the same values of the other "
        "varied keys: the metric and, in brackets, its difference from the exact design's "
        "(relative, %; a metric that is 0 or NaN in either is shown alone).",
        "",
    ]
    header = [*(p.axis_label for p in others), "designed on", "status"]
    lines += markdown_table(header + [metric_header(m) for m in metrics], rows)
    lines.append("")
    for design in designs:
        spread = ", ".join(
            f"{_label(m)} {worst[design][m]:.1f} %"
            for m in metrics
        )
        status = f"; {broken[design]} of its cases not ok" if broken[design] else ""
        lines.append(
            f"- Designed on {_NAMES.get(design, design)}: at most {spread} from the exact "
            f"design{status}."
        )
    return lines


def _relative(value: Any, ref: Any) -> float | None:
    """100 (value / ref - 1), or None where either is missing or ref is 0."""
    try:
        v, r = float(value), float(ref)
    except (TypeError, ValueError):
        return None
    if not (math.isfinite(v) and math.isfinite(r)) or r == 0.0:
        return None
    return 100.0 * (v / r - 1.0)


def _label(metric: str) -> str:
    entry = METRICS.get(metric)
    return entry.label if entry is not None else metric


def _fmt(value: Any, metric: str) -> str:
    """A metric in its display unit (the case table's)."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        return fmt(value)
    return fmt(v * metric_label(metric)[2])
