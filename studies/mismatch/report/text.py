"""How the report writes things: metric names and display units, numbers, Markdown tables.

Lengths are shown in mm (the metrics are in m, :data:`studies.metrics.METRIC_UNITS`).
Markdown tables are written here from rows of text rather than by ``DataFrame.to_markdown``:
every cell is formatted text already (NaN, signed percentages, mm), so ``tabulate`` (which
``to_markdown`` needs) would only pad columns, and it does not escape ``|`` in cells.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from typing import Any

import pandas as pd

from studies.metrics import METRIC_UNITS

__all__ = [
    "METRIC_NAMES",
    "fmt",
    "markdown_table",
    "metric_header",
    "metric_label",
    "pct",
    "ratio",
    "slug",
]

METRIC_NAMES: dict[str, str] = {
    "rise_time_s": "rise time",
    "settling_time_s": "settling time",
    "overshoot_percent": "overshoot",
    "steady_state_error_rad": "steady-state error",
    "peak_tip_deflection_m": "peak tip deflection",
    "rms_tip_deflection_m": "RMS tip deflection",
    "residual_vibration_m": "residual vibration",
    "residual_oscillation_m": "residual oscillation",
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
_DISPLAY_UNITS = {"m": ("mm", 1e3)}


def metric_label(metric: str) -> tuple[str, str, float]:
    """(readable name, display unit, factor from SI) of a metric."""
    unit = METRIC_UNITS.get(metric, "")
    shown, factor = _DISPLAY_UNITS.get(unit, (unit, 1.0))
    return METRIC_NAMES.get(metric, metric), shown, factor


def metric_header(metric: str) -> str:
    """``"residual vibration (mm)"``."""
    name, unit, _ = metric_label(metric)
    return f"{name} ({unit})" if unit and unit != "bool" else name


def fmt(value: Any, digits: int = 4) -> str:
    """A value as text: ``NaN``, ``inf``, ``yes``/``no``, floats to ``digits`` digits."""
    if value is None or value is pd.NA:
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


def ratio(value: float) -> str:
    """A positive ratio: 3 significant digits, whole numbers from 1000 on."""
    return f"{value:.0f}" if value >= 1e3 else f"{value:.3g}"


def pct(value: float) -> str:
    """A signed percentage: ``+1902 %``, ``+44 %``, ``-3.2 %``, ``unbounded (inf)``."""
    if math.isnan(value):
        return "n/a"
    if math.isinf(value):
        return "unbounded (inf)" if value > 0 else "-inf"
    if value >= 900:
        return f"{value:+.0f} % (x{ratio(1 + value / 100)})"
    return f"{value:+.0f} %" if abs(value) >= 100 else f"{value:+.3g} %"


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[Any]]) -> list[str]:
    """A Markdown table's lines (cells as given, ``|`` escaped)."""

    def cell(text: Any) -> str:
        return str(text).replace("|", "\\|").replace("\n", " ")

    lines = ["| " + " | ".join(cell(h) for h in header) + " |"]
    lines.append("|" + "|".join("---" for _ in header) + "|")
    lines += ["| " + " | ".join(cell(c) for c in row) + " |" for row in rows]
    return lines


def slug(text: str) -> str:
    """A file-name part: ``predictor.errors.hub_inertia`` -> ``predictor_errors_hub_inertia``."""
    return re.sub(r"[^A-Za-z0-9]+", "_", text).strip("_")
