"""How the report writes things: metric names and display units, the kinds' names,
numbers, Markdown tables.

Names, units and display units of the metrics are their registry's
(:data:`studies.metrics.METRICS`: lengths shown in mm).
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

from mpc.errors import InputError
from studies.metrics import METRICS

__all__ = [
    "controller_text",
    "fmt",
    "markdown_table",
    "metric_header",
    "metric_label",
    "pct",
    "plant_text",
    "ratio",
    "slug",
]

def metric_label(metric: str) -> tuple[str, str, float]:
    """(readable name, display unit, factor from SI) of a metric (:data:`studies.metrics.
    METRICS`; a name it does not know is shown as it is, unitless)."""
    entry = METRICS.get(metric)
    if entry is None:
        return metric, "", 1.0
    return entry.label, entry.display_unit, entry.display_scale


def metric_header(metric: str) -> str:
    """``"residual vibration (mm)"``."""
    entry = METRICS.get(metric)
    return entry.header if entry is not None else metric


def plant_text(base: dict[str, Any], how: str = "describe") -> str:
    """The base's truth plant in words (its registry entry's ``describe`` or ``noun``), from
    a stored configuration; an unknown kind (an old or foreign record) by its name."""
    from studies.registry import PLANTS

    entry = PLANTS.get(base.get("plant"))
    if entry is None:
        return f"the {base.get('plant')} truth"
    try:
        settings = entry.settings.from_dict(
            {k: base[k] for k in entry.settings.keys() if k in base}
        )
    except InputError:
        return entry.label
    return getattr(entry, how)(settings)


def controller_text(base: dict[str, Any]) -> str:
    """The base's controller for the setup line: ``"MPC, Ts = 0.01 s, p = 70, m = 5;
    tuning 'balanced' (the default): output weights [1, 1], ..."`` (its kind's summary and
    design)."""
    from studies.registry import CONTROLLERS

    ctrl = base["controller"]
    entry = CONTROLLERS.get(ctrl.get("kind"))
    if entry is None:
        return f"{ctrl.get('kind')}, Ts = {ctrl.get('Ts')} s"
    try:
        own = {k: ctrl[k] for k in entry.settings.keys() if k in ctrl}
        settings = entry.settings.from_dict(own)
        summary, design = entry.summary(settings), _designed(entry, settings, base)
    except InputError:
        summary = design = ""
    return (
        f"{entry.title}, Ts = {ctrl['Ts']} s"
        + (f", {summary}" if summary else "")
        + (f"; {design}" if design else "")
    )


def _designed(entry: Any, settings: Any, base: dict[str, Any]) -> str:
    """The kind's design line: as built on the base's rig where the kind can say
    (``ControllerKind.designed``: the MPC's terminal weight actually used, issue 21), else
    from its settings."""
    if entry.designed is None:
        return str(entry.design(settings))
    from studies.build import build_predictor
    from studies.registry import ControllerContext
    from studies.run import RunSpec

    try:
        run = RunSpec.from_dict(base)
        context = ControllerContext(
            run.predictor_rig, build_predictor(run), run.controller.Ts, settings, run.theta_ref
        )
        return str(entry.designed(settings, context))
    except (InputError, TypeError, ValueError):  # a base this build cannot read
        return str(entry.design(settings))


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
