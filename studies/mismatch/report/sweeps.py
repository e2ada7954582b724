"""The one-factor-at-a-time part of a study: per sweep axis a table, a figure, thresholds.

A function of the results table (its ``part`` and ``sweep_key`` columns,
:mod:`studies.mismatch.dataset`) and ``study.json``'s ``sweep``: it never runs a case.

Each axis's levels are taken in the order the study lists them (a study lists each from
mild to severe, as the shipped ``imperfections`` does), after the *base level* (the grid
point's base case: every imperfection off). The cases are grouped by grid point (e.g.
``controller.kind``: MPC and PI side by side); each level is compared with the base case of
its own group. Stated in the metrics' thresholds (``Metric.threshold``,
:data:`studies.metrics.METRICS`) and the report:

* the metrics: settling time, peak tip deflection and the *residual oscillation*, the RMS
  of the tip deflection about its mean over the last second, the metric
  ``residual_oscillation_m`` (``residual_vibration_m`` is the RMS about zero, so a static
  deflection such as gravity's sag would count as vibration); for results from before that
  metric, from the saved trajectory, and where none was saved ``residual_vibration_m``
  stands in and the report says how many;
* a metric *degrades* at a level when it exceeds the base's by its threshold: settling time
  +10 %, peak tip deflection +10 %, residual oscillation x2 and above 0.1 mm RMS (a floor:
  the ideal loop's is numerically zero); a level that fails (below), or a metric of NaN
  (never settled), degrades every metric;
* a level *fails* when its case is not ``ok`` or never settles into the 2 % band:
  ``unstable`` (a divergence criterion of :mod:`studies.mismatch.case`), ``limit cycle``
  (its sustained-oscillation criterion), ``failed`` (the plant or controller raised) or
  ``not settled`` (ok, settling time NaN);
* *which imperfection degrades a metric first*: the axes in the order of the position of
  their first degrading level in their list (1 = the mildest listed), ties broken by the
  larger degradation there; then those that never degrade it. Positions compare the
  study's lists, so a study should list each axis from its typical value outwards.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from studies.metrics import METRICS
from studies.mismatch.report.text import fmt, markdown_table, metric_header, metric_label, slug
from studies.registry import CONTROLLERS

__all__ = [
    "case_class",
    "first_levels",
    "sweep_figure",
    "sweep_headline",
    "sweep_levels",
    "sweep_metrics",
    "sweep_table",
]

#: The window of the residual oscillation, s (that of ``residual_vibration_m``).
RESIDUAL_WINDOW = 1.0


def sweep_metrics() -> tuple[str, ...]:
    """The metrics of the sweep tables and figures, in order: those with a degradation
    threshold (``Metric.threshold``, :data:`studies.metrics.METRICS`)."""
    return METRICS.with_threshold()

BASE_LABEL = "base"


def residual_oscillation(table: pd.DataFrame, results_dir: Path | None) -> pd.Series:
    """Per row: the RMS of the tip deflection about its mean over the last
    :data:`RESIDUAL_WINDOW`, m: the table's ``residual_oscillation_m`` (studies.metrics),
    else from the saved trajectory (results from before that metric), else
    ``residual_vibration_m`` (its ``attrs["stand_ins"]`` counts those)."""
    from studies.trajectory import Trajectory

    values, stand_ins = [], 0
    for row in table.itertuples():
        known = getattr(row, "residual_oscillation_m", math.nan)
        if isinstance(known, float) and math.isfinite(known):
            values.append(known)
            continue
        path = None
        if results_dir is not None and isinstance(row.trajectory, str):
            path = Path(results_dir) / row.trajectory
        if path is not None and path.exists():
            traj = Trajectory.load(path)
            final = traj.time >= traj.time[-1] - RESIDUAL_WINDOW - 1e-12
            values.append(float(np.std(traj.tip_deflection[final])))
        else:
            values.append(float(row.residual_vibration_m))
            stand_ins += 1
    out = pd.Series(values, index=table.index, dtype=float)
    out.attrs["stand_ins"] = stand_ins
    return out


def threshold_text(metric: str) -> str:
    """``"+10 %"``, ``"x2 and > 0.1 mm"``: a metric's degradation threshold."""
    entry = METRICS[metric]
    threshold = entry.threshold
    assert threshold is not None, metric  # sweep_metrics() only
    kind, value = threshold.kind, threshold.value
    text = f"+{value * 100:.0f} %" if kind == "relative" else f"x{value:g}"
    if threshold.floor:
        text += f" and > {threshold.floor * entry.display_scale:g} {entry.display_unit}"
    return text


def _limit(metric: str, base: float) -> float:
    threshold = METRICS[metric].threshold
    assert threshold is not None, metric
    return threshold.limit(base)


def case_class(row: pd.Series) -> str:
    """``ok``, ``not settled``, ``limit cycle``, ``unstable`` or ``failed`` (module text)."""
    status = str(row["status"])
    if status == "failed":
        return "failed"
    if status == "unstable":
        reason = str(row.get("reason") or "")
        return "limit cycle" if "limit cycle" in reason else "unstable"
    if pd.isna(row.get("settling_time_s")):
        return "not settled"
    return "ok"


def _level_label(level: dict[str, Any], axis: str) -> str:
    if list(level) == [axis]:
        value = level[axis]
        return f"{value:.4g}" if isinstance(value, float) else json.dumps(value)

    def name(key: str) -> str:  # truth.hub.breakaway_torque -> hub.breakaway_torque
        return key.split(".", 1)[1] if key.startswith(("truth.", "loop.")) else key

    return ", ".join(
        f"{name(k)}={v:.4g}" if isinstance(v, float) else f"{name(k)}={v}" for k, v in level.items()
    )


def sweep_levels(study: dict[str, Any], axis: str) -> list[tuple[str, dict[str, Any]]]:
    """(label, level) of an axis, the base level first; each level gives every key the
    axis sets (the base's value where that level sets none)."""
    levels = study["sweep"][axis]
    keys = list(dict.fromkeys(k for level in levels for k in level))
    base = {}
    for key in keys:
        node: Any = study["base"]
        for part in key.split("."):
            node = node.get(part) if isinstance(node, dict) else None
        base[key] = node
    # A named axis's labels show the keys that differ between its levels (a key set to
    # the same value by every level, e.g. stiction's T_c, is in the section's text).
    full = [{**base, **level} for level in levels]
    shown = [k for k in keys if len({json.dumps(f[k]) for f in full}) > 1] or keys
    out = [(f"{BASE_LABEL} ({_level_label({k: base[k] for k in shown}, axis)})", base)]
    # Each level with every key of the axis (the base's value where it sets none), so a
    # case is matched on all of them.
    return out + [(_level_label({k: f[k] for k in shown}, axis), f) for f in full]


def constant_keys(study: dict[str, Any], axis: str) -> dict[str, Any]:
    """The keys every level of a named axis sets to one value (not in its labels)."""
    levels = study["sweep"][axis]
    if len(levels) < 2:
        return {}
    first = levels[0]
    return {k: v for k, v in first.items() if all(lv.get(k, object()) == v for lv in levels)}


def _groups(table: pd.DataFrame, study: dict[str, Any]) -> list[tuple[str, pd.DataFrame]]:
    keys = [k for k in study["grid"] if k in table]
    if not keys:
        return [("", table)]
    out = []
    for values, group in table.groupby(keys, sort=False, dropna=False):
        values = values if isinstance(values, tuple) else (values,)
        if keys == ["controller.kind"]:
            entry = CONTROLLERS.get(values[0])
            name = entry.label if entry is not None else str(values[0])
        else:
            name = ", ".join(f"{k}={v}" for k, v in zip(keys, values, strict=True))
        out.append((name, group))
    return out


def _degradation(metric: str, value: float, base: float, failing: bool) -> tuple[float, bool]:
    """(ratio value / base, degraded) of one level."""
    if failing or not math.isfinite(value):
        return math.inf, True
    if not (math.isfinite(base) and base > 0):
        return math.nan, False
    return value / base, bool(value > _limit(metric, base))


def sweep_table(table: pd.DataFrame, study: dict[str, Any], axis: str) -> pd.DataFrame:
    """One row per (group, level) of an axis: ``group``, ``level`` (label), ``position``
    (0 = base), ``case_id``, ``outcome`` (:func:`case_class`), each metric, its
    ``<metric>_ratio`` to the group's base and ``<metric>_degraded``; levels without a
    result are left out."""
    rows = []
    levels = sweep_levels(study, axis)
    for name, group in _groups(table, study):
        base = group[group.part == "grid"]
        on_axis = group[group.sweep_key == axis]
        base_row = base.iloc[0] if len(base) else None
        for position, (label, level) in enumerate(levels):
            if position == 0:
                found = base_row
            else:
                match = np.ones(len(on_axis), dtype=bool)
                for key, value in level.items():
                    column = on_axis[key]
                    want = json.dumps(value) if isinstance(value, list) else value
                    match &= (column == want).fillna(False).to_numpy(dtype=bool)
                found = on_axis[match].iloc[0] if match.any() else None
            if found is None:
                continue
            cls = case_class(found)
            row: dict[str, Any] = {"axis": axis, "group": name, "level": label,
                                   "position": position, "case_id": found["case_id"],
                                   "outcome": cls}  # fmt: skip
            for metric in sweep_metrics():
                value = float(found[metric]) if pd.notna(found[metric]) else math.nan
                ref = math.nan
                if base_row is not None and case_class(base_row) == "ok":
                    ref = float(base_row[metric])
                ratio, degraded = _degradation(metric, value, ref, cls != "ok")
                row |= {metric: value, f"{metric}_ratio": ratio,
                        f"{metric}_degraded": degraded and position > 0}  # fmt: skip
            rows.append(row)
    return pd.DataFrame(rows)


def first_levels(rows: pd.DataFrame) -> pd.DataFrame:
    """Per (axis, group): the first degrading level of each metric and the first failing
    level (labels; ``""`` for none), with their positions (inf for none) and the ratio."""
    out = []
    for (axis, group), sub in rows.groupby(["axis", "group"], sort=False):
        sub = sub.sort_values("position")
        n_levels = int(sub.position.max())
        entry: dict[str, Any] = {"axis": axis, "group": group, "levels": n_levels}
        failing = sub[(sub["outcome"] != "ok") & (sub.position > 0)]
        entry["first_failing"] = failing.level.iloc[0] if len(failing) else ""
        entry["first_failing_class"] = failing["outcome"].iloc[0] if len(failing) else ""
        entry["first_failing_position"] = (
            int(failing.position.iloc[0]) if len(failing) else math.inf
        )
        for metric in sweep_metrics():
            bad = sub[sub[f"{metric}_degraded"].astype(bool)]
            entry[f"{metric}_first"] = bad.level.iloc[0] if len(bad) else ""
            entry[f"{metric}_position"] = int(bad.position.iloc[0]) if len(bad) else math.inf
            entry[f"{metric}_ratio"] = (
                float(bad[f"{metric}_ratio"].iloc[0]) if len(bad) else math.nan
            )
        out.append(entry)
    return pd.DataFrame(out)


def _ratio_text(ratio: float) -> str:
    if ratio == math.inf:
        return "fails"
    return f"x{ratio:.3g}" if math.isfinite(ratio) else "n/a"


def sweep_headline(first: pd.DataFrame, names: dict[str, str]) -> list[str]:
    """The headline bullets: per metric and group, the axes in the order they degrade it
    (module text: first those that degrade it at their mildest listed level, then by the
    position of their first degrading level), and those that never do; per group, where
    the loop fails."""
    if first.empty:
        return ["No sweep result."]
    lines = []
    for metric in sweep_metrics():
        label = metric_label(metric)[0]
        lines.append(f"- **{label}** (degraded: {threshold_text(metric)} over the base):")
        for group, sub in first.groupby("group", sort=False):
            order = sub.assign(
                _r=-sub[f"{metric}_ratio"].fillna(0.0).replace(math.inf, 1e300)
            ).sort_values([f"{metric}_position", "_r"], kind="stable")
            hit = order[np.isfinite(order[f"{metric}_position"].astype(float))]
            items = [
                f"{names.get(r.axis, r.axis)} at {getattr(r, f'{metric}_first')} (level "
                f"{int(getattr(r, f'{metric}_position'))} of {r.levels}, "
                f"{_ratio_text(getattr(r, f'{metric}_ratio'))})"
                for r in hit.itertuples()
            ]
            never = [names.get(a, a) for a in order.axis if a not in set(hit.axis)]
            text = "; ".join(items) if items else "none"
            if never:
                text += "; never: " + ", ".join(never)
            lines.append(f"  - {group + ': ' if group else ''}{text}")
    for group, sub in first.groupby("group", sort=False):
        failing = sub[sub.first_failing != ""]
        who = f"{group}" if group else "The loop"
        if failing.empty:
            lines.append(f"- **{who}** fails on no sweep level (every case ok and settled)")
            continue
        items = [
            f"{names.get(r.axis, r.axis)} at {r.first_failing} ({r.first_failing_class})"
            for r in failing.sort_values("first_failing_position", kind="stable").itertuples()
        ]
        lines.append(f"- **{who} fails** first on: " + "; ".join(items))
    return lines


def sweep_figure(rows: pd.DataFrame, axis: str, title: str, path: Path) -> None:
    """Each sweep metric against the level (evenly spaced, base first), one line per group;
    failing levels marked above the axes (x: unstable or limit cycle, triangle: not
    settled, square: failed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sub = rows[rows.axis == axis]
    labels = list(dict.fromkeys(sub.sort_values("position").level))
    fig, axes = plt.subplots(1, len(sweep_metrics()), figsize=(4.2 * len(sweep_metrics()), 3.4))
    markers = {"unstable": "x", "limit cycle": "x", "not settled": "^", "failed": "s"}
    for ax, metric in zip(axes, sweep_metrics(), strict=True):
        name, unit, factor = metric_label(metric)
        for i, (group, g) in enumerate(sub.groupby("group", sort=False)):
            colour = f"C{i}"
            ok = g[g["outcome"] == "ok"]
            ax.plot(ok.position, ok[metric] * factor, "o-", color=colour, label=group or None)
            for cls, marker in markers.items():
                bad = g[g["outcome"] == cls]
                if len(bad):
                    ax.plot(bad.position, np.full(len(bad), 1.02), marker, color=colour,
                            transform=ax.get_xaxis_transform(), clip_on=False,
                            label=f"{group} {cls}".strip())  # fmt: skip
            base = g[g.position == 0]
            if len(base) and math.isfinite(base[metric].iloc[0]):
                limit = _limit(metric, base[metric].iloc[0])
                ax.axhline(limit * factor, color=colour, lw=0.8, ls=":")
        ticks = ["base", *labels[1:]]
        if any(", " in t for t in ticks):  # a named axis: one key per line
            ax.set_xticks(range(len(ticks)), [t.replace(", ", "\n") for t in ticks], fontsize=6)
        else:
            ax.set_xticks(range(len(ticks)), ticks, rotation=35, ha="right", fontsize=7)
        ax.set_ylabel(f"{name} ({unit})" if unit else name)
        ax.grid(True, alpha=0.3)
        values = sub[metric].to_numpy(dtype=float) * factor
        values = values[np.isfinite(values) & (values > 0)]
        if len(values) and values.max() / values.min() > 30:
            ax.set_yscale("log")
    handles, names = axes[0].get_legend_handles_labels()
    if handles:
        fig.legend(handles, names, loc="upper right", fontsize=7, ncol=min(4, len(handles)))
    fig.suptitle(title, fontsize=9, x=0.01, ha="left")
    fig.tight_layout(rect=(0, 0, 1, 0.9))
    fig.savefig(path, dpi=110)
    plt.close(fig)


def sweep_section(
    table: pd.DataFrame, study: dict[str, Any], out: Path, names: dict[str, str]
) -> tuple[list[str], list[str]]:
    """The report's sweep section and its headline (Markdown lines); writes
    ``sweeps.csv`` (every row of :func:`sweep_table`), ``sweep_thresholds.csv``
    (:func:`first_levels`) and ``figures/sweep_<axis>.png``."""
    swept = table[table.part.isin(["grid", "sweep"])].copy()
    oscillation = residual_oscillation(swept, out)
    swept["residual_oscillation_m"] = oscillation
    frames = [sweep_table(swept, study, axis) for axis in study["sweep"]]
    rows = pd.concat([f for f in frames if len(f)], ignore_index=True) if any(
        len(f) for f in frames) else pd.DataFrame()  # fmt: skip
    if rows.empty:
        return ["No sweep case has a result yet."], ["No sweep result."]
    rows.to_csv(out / "sweeps.csv", index=False)
    first = first_levels(rows)
    first.to_csv(out / "sweep_thresholds.csv", index=False)
    md = [
        "Each axis is varied alone, every other imperfection off; levels in the order the "
        "study lists them (mild to severe), after the base level (every imperfection off). "
        "Each level is compared with the base case of its own controller. A metric is "
        "*degraded* when it exceeds the base's by: "
        + ", ".join(f"{metric_header(m)} {threshold_text(m)}" for m in sweep_metrics())
        + ". A level *fails* when its case is unstable (a divergence criterion), in a limit "
        "cycle (a sustained tip oscillation above 1 % of L, or the inputs oscillating over "
        "half their amplifier range), failed (the plant or controller "
        "raised) or never settled into the 2 % band; a failing level degrades every metric. "
        "Residual oscillation: the RMS tip deflection about its mean over the last second "
        "(a static deflection such as gravity's sag is not vibration), the table's "
        "`residual_oscillation_m`"
        + (
            f" ({oscillation.attrs['stand_ins']} case(s) without one: their residual vibration "
            "about zero instead)"
            if oscillation.attrs["stand_ins"]
            else ""
        )
        + ". Ratios are to the base; `fails`: the level failed. Every row: "
        "[sweeps.csv](sweeps.csv); first levels: [sweep_thresholds.csv](sweep_thresholds.csv).",
        "",
    ]
    header = ["first level", *[metric_header(m) for m in sweep_metrics()], "fails at"]
    summary = []
    for r in first.itertuples():
        cells = [
            f"{getattr(r, f'{m}_first')} ({_ratio_text(getattr(r, f'{m}_ratio'))})"
            if getattr(r, f"{m}_first") else "-"
            for m in sweep_metrics()
        ]  # fmt: skip
        fails = f"{r.first_failing} ({r.first_failing_class})" if r.first_failing else "-"
        summary.append([f"{names.get(r.axis, r.axis)}" + (f", {r.group}" if r.group else ""),
                        *cells, fails])  # fmt: skip
    md += ["### First degrading and failing levels", ""]
    md += [*markdown_table(["axis", *header[1:]], summary), ""]
    for axis in study["sweep"]:
        sub = rows[rows.axis == axis]
        if sub.empty:
            continue
        title = names.get(axis, axis)
        path = out / "figures" / f"sweep_{slug(axis)}.png"
        sweep_figure(rows, axis, f"{title} (`{axis}`)", path)
        fixed = constant_keys(study, axis)
        also = "; every level sets " + ", ".join(f"`{k}` = {v}" for k, v in fixed.items())
        md += [f"### {title}", "", f"`{axis}`{also if fixed else ''}", ""]
        table_rows = []
        for r in sub.itertuples():
            cells = []
            for m in sweep_metrics():
                _, _, factor = metric_label(m)
                value = getattr(r, m)
                ratio = getattr(r, f"{m}_ratio")
                text = fmt(value * factor) if math.isfinite(value) else "NaN"
                if r.position > 0:
                    flag = ", degraded" if getattr(r, f"{m}_degraded") else ""
                    text += f" ({_ratio_text(ratio)}{flag})"
                cells.append(text)
            table_rows.append([r.level, r.group, r.outcome, *cells, f"`{r.case_id}`"])
        md += markdown_table(
            ["level", "controller" if "controller.kind" in study["grid"] else "group",
             "outcome", *[metric_header(m) for m in sweep_metrics()], "case"],
            table_rows,
        )  # fmt: skip
        md += ["", f"![{title}](figures/{path.name})", ""]
    return md, sweep_headline(first, names)


def axis_names(study: dict[str, Any], params: Sequence[Any]) -> dict[str, str]:
    """Readable names of the sweep axes: a dotted key's parameter name, or the axis name."""
    by_key = {p.key: p.name for p in params}
    return {axis: by_key.get(axis, axis.replace("_", " ")) for axis in study["sweep"]}
