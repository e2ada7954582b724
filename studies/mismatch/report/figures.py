"""The report's figures (matplotlib): sensitivity plots, heat maps, the summary runs.

Sensitivity plots draw each report metric against one varied parameter (ok cases on the
lines; unstable, failed and never-settled cases marked along the top; the nominal case as
a star). Heat maps colour a metric over a two-parameter grid (unstable, failed and NaN
cells hatched and named). :func:`runs_figure` overlays saved trajectories (best, nominal,
worst).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from matplotlib import colormaps
from matplotlib.colors import LogNorm, Normalize
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from studies.mismatch.report.analysis import closest, matching, slice_text
from studies.mismatch.report.parameters import Parameter
from studies.mismatch.report.text import fmt, metric_label
from studies.trajectory import Trajectory

__all__ = ["heatmap_figure", "runs_figure", "sensitivity_figure"]

_LABEL_BOX = {"facecolor": "white", "edgecolor": "none", "alpha": 0.85, "pad": 1.5}
_OUTSIDE = (  # status, marker, colour, label: drawn just above the axes
    ("unstable", {"marker": "x", "color": "tab:red"}, "unstable"),
    ("failed", {"marker": "s", "color": "black"}, "failed"),
    ("nan", {"marker": "^", "facecolor": "none", "edgecolor": "tab:purple"},
     "ok, metric NaN (never settled)"),
)  # fmt: skip


def _figure(n_axes: int, height: float = 2.6) -> tuple[Figure, list[Any]]:
    fig = Figure(figsize=(7.0, 0.6 + height * n_axes), layout="constrained")
    return fig, list(fig.subplots(n_axes, 1, squeeze=False)[:, 0])


def _use_log(values: Any) -> bool:
    finite = np.asarray(values, dtype=float)
    finite = finite[np.isfinite(finite)]
    return bool(finite.size) and finite.min() > 0 and finite.max() / finite.min() > 30.0


def sensitivity_figure(
    study: dict[str, Any],
    param: Parameter,
    params: Sequence[Parameter],
    table: pd.DataFrame,
    metrics: Sequence[str],
    path: Path,
) -> str:
    """Each metric vs ``param`` (one line per value of another grid parameter, the rest
    nearest nominal; Monte Carlo: every case); returns what is drawn, in words."""
    fig, axes = _figure(len(metrics))
    others = [q for q in params if q.key != param.key]
    if study["monte_carlo"] or not others:
        groups = [("cases", table)]
        what = "every case" if study["monte_carlo"] else "one line"
    else:
        line = next((q for q in others if not q.sampled), others[0])
        fixed = {q.key: closest(q)[0] for q in others if q.key != line.key}
        base = matching(table, fixed)
        groups = [
            (f"{line.name} = {line.format(v)}" + (" (nominal)" if v == line.nominal else ""),
             base[base[line.key] == v])
            for v in line.values
            if (base[line.key] == v).any()
        ]  # fmt: skip
        what = f"one line per value of {line.name}" + (
            f", {slice_text(params, fixed)}" if fixed else ""
        )
    shown_rows = pd.concat([g for _, g in groups]) if groups else table
    cmap = colormaps["viridis"]
    nominal = table[table.nominal.astype(bool)]
    for ax, metric in zip(axes, metrics, strict=True):
        name, unit, factor = metric_label(metric)
        shown: list[float] = []
        for g, (label, members) in enumerate(groups):
            ok = members[(members.status == "ok") & np.isfinite(members[metric].astype(float))]
            pts = ok.drop_duplicates(param.key).sort_values(param.key, key=_positions(param))
            xs = [param.position(v) for v in pts[param.key]]
            ys = (pts[metric].astype(float) * factor).tolist()
            shown += ys
            colour = cmap(g / max(len(groups) - 1, 1)) if len(groups) > 1 else "tab:blue"
            if study["monte_carlo"]:
                ax.scatter(xs, ys, s=14, color=colour, label="ok cases")
            else:
                ax.plot(xs, ys, "o-", color=colour, label=label, ms=4)
        outside = table if study["monte_carlo"] else shown_rows
        flags = {
            "unstable": outside.status == "unstable",
            "failed": outside.status == "failed",
            "nan": (outside.status == "ok") & outside[metric].isna(),
        }
        for status, style, label in _OUTSIDE:
            xs = [param.position(v) for v in outside.loc[flags[status], param.key]]
            if xs:
                ax.scatter(xs, [1.04] * len(xs), transform=ax.get_xaxis_transform(), label=label,
                           zorder=5, clip_on=False, **style)  # fmt: skip
        if not nominal.empty and nominal.iloc[0]["status"] == "ok":
            row = nominal.iloc[0]
            if math.isfinite(row[metric]) and row[param.key] in param.values:
                ax.scatter([param.position(row[param.key])], [row[metric] * factor], marker="*",
                           s=150, color="tab:orange", edgecolor="black", zorder=6,
                           label="nominal case")  # fmt: skip
                shown.append(row[metric] * factor)
        if _use_log(shown):
            ax.set_yscale("log")
        ax.set_ylabel(f"{name} ({unit})" if unit else name)
        ax.grid(True, alpha=0.3)
        if param.kind != "continuous":
            ax.set_xticks(range(len(param.values)))
            ax.set_xticklabels([param.format(v, signed=False) for v in param.values])
            ax.set_xlim(-0.5, len(param.values) - 0.5)
    axes[-1].set_xlabel(param.axis_label)
    handles, labels = axes[0].get_legend_handles_labels()
    if handles:
        unique = dict(zip(labels, handles, strict=True))
        axes[0].legend(unique.values(), unique.keys(), fontsize=7, loc="best")
    fig.suptitle(f"{study['name']}: metrics vs {param.name}")
    fig.savefig(path, dpi=110)
    return what


def _positions(param: Parameter) -> Any:
    return lambda column: column.map(param.position)


def heatmap_figure(
    study: dict[str, Any],
    px: Parameter,
    py: Parameter,
    table: pd.DataFrame,
    metric: str,
    path: Path,
) -> None:
    """``metric`` over the (px, py) grid: ok cells coloured (log scale over a wide range),
    unstable, failed and NaN cells hatched and named, cells without a case "not run"."""
    name, unit, factor = metric_label(metric)
    nx, ny = len(px.values), len(py.values)
    cells = {
        (py.values.index(row[py.key]), px.values.index(row[px.key])): row
        for _, row in table.iloc[::-1].iterrows()  # the first case of a cell wins
    }
    grid = np.full((ny, nx), np.nan)
    for (i, j), row in cells.items():
        if row["status"] == "ok" and math.isfinite(row[metric]):
            grid[i, j] = row[metric] * factor
    finite = grid[np.isfinite(grid)]
    fig = Figure(figsize=(3.1 + 0.9 * nx, 2.2 + 0.6 * ny), layout="constrained")
    ax = fig.subplots()
    if finite.size and _use_log(finite):
        norm: Any = LogNorm(vmin=float(finite.min()), vmax=float(finite.max()))
    elif finite.size:
        lo, hi = float(finite.min()), float(finite.max())
        norm = Normalize(vmin=lo, vmax=hi if hi > lo else lo + 1.0)
    else:
        norm = Normalize(0.0, 1.0)
    image = ax.imshow(np.ma.masked_invalid(grid), origin="lower", aspect="auto", cmap="viridis",
                      norm=norm)  # fmt: skip
    for i in range(ny):
        for j in range(nx):
            row = cells.get((i, j))
            if row is None:
                ax.text(j, i, "not run", ha="center", va="center", fontsize=7, color="grey")
                continue
            box, text, colour = None, "", "white"
            if row["status"] != "ok" or not math.isfinite(row[metric]):
                nan, box = row["status"] == "ok", _LABEL_BOX
                ax.add_patch(Rectangle((j - 0.5, i - 0.5), 1, 1, lw=0,
                                       facecolor="white" if nan else "lightgrey",
                                       edgecolor="tab:purple" if nan else "tab:red",
                                       hatch="//" if nan else "xx"))  # fmt: skip
                text = "NaN" if nan else str(row["status"])
                colour = {"NaN": "tab:purple", "unstable": "tab:red"}.get(text, "black")
            elif nx * ny <= 150:
                text = fmt(float(grid[i, j]), 3)
                colour = "black" if norm(grid[i, j]) > 0.6 else "white"
            if bool(row["nominal"]):
                text = f"{text}\n(nominal)"
            if text:
                ax.text(j, i, text, ha="center", va="center", fontsize=7, color=colour, bbox=box)
    ax.set_xticks(range(nx), [px.format(v, signed=False) for v in px.values])
    ax.set_yticks(range(ny), [py.format(v, signed=False) for v in py.values])
    ax.set_xlabel(px.axis_label)
    ax.set_ylabel(py.axis_label)
    fig.colorbar(image, ax=ax, label=f"{name} ({unit})" if unit else name)
    ax.set_title(f"{study['name']}: {name}; hatched: unstable / failed / NaN", fontsize=9)
    fig.savefig(path, dpi=110)


def runs_figure(
    runs: Mapping[str, tuple[str, Trajectory]], path: Path, by: str = "residual vibration"
) -> None:
    """Hub angle, tip deflection, v_m and v_p of ``runs`` (role -> (case label, run)); ``by``
    names the metric best and worst were chosen by (the title's)."""
    fig, axes = _figure(4, height=1.9)
    series = (
        ("theta", math.degrees(1.0), "hub angle θ (deg)"),
        ("tip_deflection", 1e3, "tip deflection w(L) (mm)"),
        ("v_m", 1.0, "motor voltage v_m (V)"),
        ("v_p", 1.0, "actuator voltage v_p (V)"),
    )
    colours = {"best": "tab:green", "nominal": "tab:blue", "worst": "tab:red"}
    for ax, (signal, scale, label) in zip(axes, series, strict=True):
        for role, (case, traj) in runs.items():
            if signal in traj.signals:
                text = f"{role}: {case}"
                ax.plot(traj.time, traj.signals[signal] * scale, lw=1.2, color=colours.get(role),
                        ls="--" if role == "best" else "-",
                        label=text if len(text) <= 70 else text[:67] + "...")  # fmt: skip
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("time t (s)")
    axes[0].legend(fontsize=7)
    fig.suptitle(f"best, nominal and worst cases (by {by})")
    fig.savefig(path, dpi=110)
