"""The report's figures: sensitivity plots, heat maps and the summary runs' time histories.

Sensitivity plots draw each report metric against one varied parameter (ok cases on the
lines; unstable, failed and never-settled cases marked along the top; the nominal case as
a star). Heat maps colour a metric over a two-parameter grid (unstable, failed and NaN
cells hatched and named). ``summary_runs.png`` overlays the best, nominal and worst runs.
Matplotlib is imported only when a figure is drawn.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from studies.mismatch.report._format import _fmt, _metric_label
from studies.mismatch.report.parameters import Parameter
from studies.mismatch.report.rows import _closeness, _fixed_text, _matching, _Row
from studies.mismatch.spec import StudySpec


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
