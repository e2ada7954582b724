"""Formatting shared by the report's modules: metric names and units, numbers, markdown.

Readable metric names and display units (lengths in mm), numbers as text (``NaN``,
``inf``, signed percentages, ratios), markdown tables, file-name slugs, and the value
helpers the parameters and tables share.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Sequence
from typing import Any

from studies.metrics import METRIC_UNITS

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


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9]+", "_", text).strip("_")
