"""``report.md`` of a study: :func:`write_report` writes it and everything it refers to.

A function of the results table (:func:`studies.mismatch.load_results`), the study
description (``study.json``) and the saved trajectories: it never runs a case.
"""

from __future__ import annotations

import json
import logging
import math
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import pandas as pd

from mpc.validation import is_real
from studies.metrics import METRICS
from studies.mismatch.dataset import STATUSES, dotted_items, read_study, write_tables
from studies.mismatch.report.analysis import (
    METHODS,
    best_and_worst,
    pretty,
    rank_parameters,
    ranked_metrics,
    stability_boundaries,
)
from studies.mismatch.report.designs import design_comparison
from studies.mismatch.report.figures import heatmap_figure, sensitivity_figure
from studies.mismatch.report.findings import findings
from studies.mismatch.report.parameters import Parameter, fill_defaults, study_parameters
from studies.mismatch.report.summary import summary_runs
from studies.mismatch.report.text import (
    controller_text,
    fmt,
    markdown_table,
    metric_header,
    metric_label,
    pct,
    plant_text,
    slug,
)
from studies.outdir import write_atomic
from studies.run import key_label

__all__ = ["write_report"]

_log = logging.getLogger(__name__)
#: Above this many cases the case table lists the nominal and the worst ones only.
MAX_TABLE_ROWS = 200


def _metric_text(row: pd.Series, metric: str) -> str:
    value = row[metric]
    if pd.isna(value) and row["status"] == "failed":
        return ""
    if not is_real(value):
        return fmt(value)
    return fmt(float(value) * metric_label(metric)[2])


def _rig_changes(truth: dict[str, Any], paper: dict[str, Any]) -> dict[str, Any]:
    """The fields of a (complete or partial) truth rig that differ from ``paper``, the dict
    of the rig it starts from (:func:`_rig_dict`)."""
    out: dict[str, Any] = {}
    for key, value in truth.items():
        if isinstance(value, dict):
            diff = {k: v for k, v in value.items() if (paper.get(key) or {}).get(k) != v}
            if diff:
                out[key] = diff
        elif paper.get(key) != value:
            out[key] = value
    return out


def _setup(study: dict[str, Any]) -> list[str]:
    base = study["base"]
    pred, man = base["predictor"], base["manoeuvre"]
    rig_file = study.get("rig_file")
    # the runner stores the complete rig, and the study's rig file's
    base_rig = _rig_dict(study.get("rig") if rig_file else None)
    changes = dotted_items(_rig_changes(base["truth"], base_rig))
    errors = {k: v for k, v in pred["errors"].items() if v != 0}  # and every error, 0 or not
    truth = plant_text(base, "describe")
    ctrl_text = controller_text(base)
    move = "a set-point step" if not man["move_time"] else (
        f"a quintic move over {man['move_time']} s (previewed)")  # fmt: skip
    where = f"the rig file `{rig_file}`" if rig_file else "the paper's rig"
    lines = [
        f"- Truth plant: {truth}"
        + (f", on the rig file `{rig_file}`" if rig_file else "")
        + (f", with {len(changes)} change(s) from {where} (below)" if changes else ""),
        f"- Predictor (nominal): {pred['n_modes']} mode(s), {pred['coupling']} coupling (E1), "
        f"{pred['damping']} damping (G7), assumed tip mass {pred['tip_mass']} kg"
        + (f", errors {json.dumps(errors)}" if errors else ""),
        f"- Controller: {ctrl_text}",
        f"- Manoeuvre: {man['set_point_deg']} deg, {move}, {man['duration']} s simulated, "
        f"measurement noise std {man['noise_std']} V",
        f"- Cases: {study['n_cases'] or 'unknown'} (the nominal case included)",
    ]
    if changes:  # the truth's differences from its base, one row a field (issue 20 item 7)
        before_of = dotted_items(base_rig)  # lists as JSON text, as the changes' are
        rows = []
        for dotted, value in changes.items():
            label = key_label(f"truth.{dotted}")
            name, unit = label if label is not None else (dotted, "")
            before = fmt(before_of.get(dotted))  # None: a film the base lacks
            rows.append([f"{name} (`truth.{dotted}`)", unit, before, fmt(value)])
        lines += ["", *markdown_table(["truth field", "unit", where, "truth"], rows)]
    return lines


def _rig_dict(base: dict[str, Any] | None) -> dict[str, Any]:
    from fem_plant.rig import RigSpec

    return RigSpec.paper().to_dict() if base is None else base


def _varied(study: dict[str, Any], params: list[Parameter]) -> list[str]:
    if not params:
        return ["Nothing varied: the study is its nominal case alone."]
    rows = []
    dists = study["monte_carlo"].get("distributions", {})
    for p in params:
        if p.key in study["grid"]:
            values = [json.dumps(v) if isinstance(v, list) else v for v in study["grid"][p.key]]
            how = "grid: " + ", ".join(p.format(v, signed=False) for v in values)
        else:
            how = _swept(study, p) if p.key not in dists else ""
            d, scale = dists.get(p.key), 100.0 if p.relative else 1.0
            u = f" {p.unit}" if p.unit else ""
            if d is None:
                pass
            elif d["kind"] == "normal":
                mean, std = d.get("mean", 0.0) * scale, d["std"] * scale
                how = f"normal, mean {mean:.3g}{u}, std {std:.3g}{u}"
            elif d["kind"] == "choice":
                how = "choice of " + ", ".join(p.format(v, signed=False) for v in d["values"])
            else:
                kind = "log-uniform" if d["kind"] == "log_uniform" else "uniform"
                how = f"{kind} on [{d['low'] * scale:.3g}, {d['high'] * scale:.3g}]{u}"
            if d is not None and _swept(study, p):
                how = f"{_swept(study, p)}; Monte Carlo: {how}"
        rows.append([f"{p.name} (`{p.key}`)", how, p.format(p.nominal, signed=False), p.kind])
    lines = markdown_table(["parameter", "values", "nominal", "treated as"], rows)
    if study["grid"]:
        lines += ["", "Grid values are crossed (Cartesian product)."]
    if study.get("sweep"):
        lines += [
            "",
            f"Sweeps: {len(study['sweep'])} axes, {sum(map(len, study['sweep'].values()))} "
            "levels, each axis varied alone with every other key at the base (one factor "
            "at a time)" + (", crossed with the grid" if study["grid"] else "") + "; the "
            "Monte Carlo draws are cases of their own (grid x (base, sweep levels, draws)).",
        ]
    if study["monte_carlo"]:
        mc = study["monte_carlo"]
        lines += ["", f"Monte Carlo: {mc['n_cases']} samples, seed {mc['seed']}"
                  + (", crossed with the grid." if study["grid"] else ".")]  # fmt: skip
    return lines


def _swept(study: dict[str, Any], p: Parameter) -> str:
    """How the sweeps vary a key: ``"sweep: 1, 2, 3"`` (levels of its own axis and of the
    named axes that set it), or ``""``."""
    values = []
    for axis, levels in (study.get("sweep") or {}).items():
        for level in levels:
            if p.key in level:
                text = p.format(level[p.key], signed=False)
                values.append(text if axis == p.key else f"{text} ({axis})")
    return "sweep: " + ", ".join(values) if values else ""


def _monte_carlo_part(
    table: pd.DataFrame, study: dict[str, Any], out: Path
) -> tuple[list[str], pd.DataFrame]:
    """The correlation ranking of a sweep study's Monte Carlo draws, per grid point."""
    from studies.mismatch.report.sweeps import _groups

    drawn = list(study["monte_carlo"].get("distributions", {}))
    mc_study = {**study, "grid": {}, "sweep": {}, "varied_keys": drawn}
    lines, frames = [], []
    for name, group in _groups(table, study):
        sub = group[group.part == "monte_carlo"]  # the base has inf slew rates, R
        if (sub.part == "monte_carlo").sum() < 3:
            continue
        params = study_parameters(sub, mc_study)
        # residual oscillation, not vibration: gravity's static sag is not vibration
        metrics = ("residual_oscillation_m", "settling_time_s")
        ranking = rank_parameters(sub, mc_study, params, metrics)
        frames.append(ranking.assign(group=name))
        counts = sub[sub.part == "monte_carlo"].status.value_counts()
        lines += [f"### Monte Carlo{', ' + name if name else ''}", "",
                  f"{int((sub.part == 'monte_carlo').sum())} draws: "
                  + ", ".join(f"{s} {counts.get(s, 0)}" for s in STATUSES) + ".", "",
                  *_ranking(mc_study, ranking)[:-2], ""]  # fmt: skip
    ranking = pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()
    ranking.to_csv(out / "ranking.csv", index=False)
    if lines:
        lines += ["Residual oscillation: the table's `residual_oscillation_m` (RMS about the "
                  "mean over the last second: gravity's static sag does not count). As CSV: "
                  "[ranking.csv](ranking.csv) (column `group`).", ""]  # fmt: skip
    return lines or ["No Monte Carlo draws."], ranking


def _outcomes(table: pd.DataFrame, study: dict[str, Any]) -> list[str]:
    counts = table.status.value_counts()
    lines = [
        "- " + ", ".join(f"{s}: {counts.get(s, 0)}" for s in STATUSES)
        + f" (of {len(table)} cases with a result)"
    ]  # fmt: skip
    missing = (study["n_cases"] or len(table)) - len(table)
    if missing > 0:
        lines.append(f"- {missing} case(s) of the study have no result yet (not run)")
    if table.attrs.get("skipped"):
        lines.append(
            f"- {len(table.attrs['skipped'])} file(s) in cases/ left out: unreadable, incomplete "
            "or of another definition of the study (SkippedCaseWarning names them)"
        )
    for status in ("unstable", "failed"):
        reasons = table.loc[table.status == status, "reason"].fillna("no reason recorded")
        # Group reasons with their numbers taken out: cases that stopped the same way.
        kinds = reasons.str.replace(r"^aborted at t = \S+ s: ", "", regex=True).str.replace(
            r"[-+]?\d[\d.]*(?:[eE][-+]?\d+)?", "#", regex=True
        )
        for kind in kinds.value_counts().index:
            group = reasons[kinds == kind]
            lines.append(f"- {status}, {len(group)} case(s), e.g.: {group.iloc[0][:200]}")
    not_settled = int(((table.status == "ok") & table.settling_time_s.isna()).sum())
    if not_settled:
        lines.append(
            f"- {not_settled} ok case(s) never settled into the 2 % band (settling time NaN)"
        )
    return lines


def _summary_cases(
    table: pd.DataFrame,
    params: list[Parameter],
    out: Path,
    recording: bool,
    metric: str | None = None,
) -> tuple[dict[str, tuple[str, pd.Series]], dict[str, Any]]:
    """The best and worst ok cases by ``metric`` (default the first ranked one) and the
    nominal, as role -> (label, row), and their summary figure and recording
    (:func:`summary_runs`)."""
    metric = ranked_metrics()[0] if metric is None else metric
    best, worst = best_and_worst(table, metric)
    nominal = table[table.nominal.astype(bool) & (table.status != "failed")]
    roles = {role: (pretty(row, params), row) for role, row in (
        ("best", best), ("nominal", nominal.iloc[0] if len(nominal) else None), ("worst", worst)
    ) if row is not None}  # fmt: skip
    figure = out / "figures" / "summary_runs.png"
    return roles, summary_runs(roles, out, figure, recording, by=metric_label(metric)[0])


def _roles_table(
    roles: dict[str, tuple[str, pd.Series]], metrics: Sequence[str] | None = None
) -> list[str]:
    """The best, nominal and worst cases: role, label, id, status, ``metrics`` (default
    the ranked ones)."""
    metrics = ranked_metrics() if metrics is None else metrics
    header = ["role", "case", "id", "status", *[metric_header(m) for m in metrics]]
    rows = [
        [role, label, f"`{r['case_id']}`", r["status"],
         *[_metric_text(r, m) for m in metrics]]
        for role, (label, r) in roles.items()
    ]  # fmt: skip
    return markdown_table(header, rows)


def _case_table(table: pd.DataFrame, params: list[Parameter], metrics: list[str]) -> list[str]:
    shown = table
    note = []
    if len(table) > MAX_TABLE_ROWS:
        worst = table.sort_values("residual_vibration_m", ascending=False, na_position="first")
        keep = table.nominal.astype(bool) | table.index.isin(worst.index[: MAX_TABLE_ROWS - 1])
        shown = table[keep]
        note = [
            "",
            f"{len(shown)} of {len(table)} cases shown: the nominal and those with the largest "
            "residual vibration (unstable and failed first); all in cases.csv.",
        ]
    header = ["#", "case", *[p.axis_label for p in params], "status"]
    rows = [
        [i + 1, f"`{r['case_id']}`" + (" nominal" if bool(r["nominal"]) else ""),
         *[p.format(r[p.key]) for p in params], r["status"],
         *[_metric_text(r, m) for m in metrics]]
        for i, r in shown.iterrows()
    ]  # fmt: skip
    return markdown_table(header + [metric_header(m) for m in metrics], rows) + note


def _ranking(study: dict[str, Any], ranking: pd.DataFrame) -> list[str]:
    if ranking.empty:
        return ["Nothing varied, nothing to rank."]
    rows = []
    if study["monte_carlo"]:
        lines = [METHODS["spearman"], ""]
        header = ["metric", "rank", "parameter", "rho (value)", "p", "rho_d (distance)", "p_d",
                  "cases", "slope"]  # fmt: skip
        for _, e in ranking.iterrows():
            _, unit, factor = metric_label(e["metric"])
            slope = ""
            if math.isfinite(e["linear_slope"]):
                per = e["slope_unit"].split(" per ", 1)[-1]
                slope = f"{fmt(e['linear_slope'] * factor, 3)} {unit} per {per}"
            rows.append([metric_header(e["metric"]), e["rank"], e["parameter"],
                         fmt(e["spearman_rho"], 3), fmt(e["p_value"], 2),
                         fmt(e["spearman_rho_distance"], 3), fmt(e["p_value_distance"], 2),
                         e["cases"], slope])  # fmt: skip
    else:
        lines = [METHODS["one-at-a-time"], ""]
        header = ["metric", "rank", "parameter", "worst degradation", "at", "reference",
                  "worst value", "unstable / NaN / cases on slice", "slice"]  # fmt: skip
        for _, e in ranking.iterrows():
            _, unit, factor = metric_label(e["metric"])
            ref = f"{fmt(e['reference'] * factor)} {unit}"
            if e["reference_case"] != "nominal case":
                ref += f" ({e['reference_case']})"
            worst = e["worst_value"]
            worst = (f"{fmt(worst * factor)} {unit}" if math.isfinite(worst)
                     else e["worst_status"] or "n/a")  # fmt: skip
            rows.append([metric_header(e["metric"]), e["rank"], e["parameter"],
                         pct(e["worst_degradation_percent"]), e["worst_at"], ref, worst,
                         f"{e['unstable_on_slice']} / {e['not_settled_on_slice']} / {e['cases']}",
                         e["slice"]])  # fmt: skip
    return lines + markdown_table(header, rows) + ["", "As CSV: [ranking.csv](ranking.csv)."]


def write_report(results_dir: str | Path, *_legacy: Any, recording: bool = True) -> Path:
    """Write a study's report: ``report.md`` with its CSV tables, figures and recording.

    Parameters
    ----------
    results_dir : str or Path
        The study's results folder (``study.json``, ``cases/``). Everything is read from
        it: the results table (written first, :func:`studies.mismatch.write_tables`) and
        the saved trajectories; nothing is simulated.
    recording : bool, default True
        Also write ``summary.rrd``: the best, nominal and worst runs in Rerun.

    Returns
    -------
    Path
        ``report.md``. Beside it: ``results.parquet``, ``cases.csv``, ``ranking.csv``,
        ``stability.csv``, ``figures/*.png`` (replaced) and ``summary.rrd``.

    Notes
    -----
    The sections, in order: setup; what varied; findings (generated from the results);
    outcomes; the cases; sensitivity plots; heat maps (two-parameter grids); the ranking;
    the stability boundary; the best, nominal and worst cases. The methods are in
    :mod:`studies.mismatch.report.analysis` and in the report's text. The earlier form
    ``write_report(spec, results, out_dir)`` is accepted too (the folder is its last
    positional argument; the others are not used).
    """
    out = Path(_legacy[-1] if _legacy else results_dir)
    study = read_study(out)
    table = fill_defaults(write_tables(out), study)
    params = study_parameters(table, study)
    figures = out / "figures"
    figures.mkdir(parents=True, exist_ok=True)
    for stale in figures.glob("*.png"):
        stale.unlink()
    if study["sweep"]:
        return _write_sweep_report(out, study, table, params, recording)
    ranking = rank_parameters(table, study, params)
    ranking.to_csv(out / "ranking.csv", index=False)
    boundaries = stability_boundaries(table, study, params)
    boundaries.to_csv(out / "stability.csv", index=False)
    metrics = [m for m in study["metrics"] or ranked_metrics() if m in table]
    known = [m for m in METRICS.names() if m in table]
    has_metrics = bool(table[known].notna().any().any()) if len(table) else False

    sensitivity = []
    for p in params if has_metrics else ():
        path = figures / f"sensitivity_{slug(p.key)}.png"
        what = sensitivity_figure(study, p, params, table, metrics, path)
        sensitivity.append((p, f"figures/{path.name}", what))
    two_d = len(study["grid"]) == 2 and not study["monte_carlo"] and len(params) == 2
    heatmaps = []
    for metric in metrics if two_d and has_metrics else ():
        heatmap_figure(study, *params, table, metric, figures / f"heatmap_{metric}.png")
        heatmaps.append((metric, f"figures/heatmap_{metric}.png"))

    roles, summary = _summary_cases(table, params, out, recording)

    md = [f"# Mismatch study `{study['name']}`", ""]
    md += [study["description"].strip(), ""] if study["description"].strip() else []
    md += ["## Setup", "", *_setup(study), "", "## What varied", "", *_varied(study, params), ""]
    md += ["## Findings", "", findings(study, table, params, ranking, boundaries), "",
           "_This paragraph is generated from the results._", ""]  # fmt: skip
    md += ["## Outcomes", "", *_outcomes(table, study), ""]
    md += [
        "Status: ok (completed, not diverging), unstable (a divergence criterion of "
        "`studies.mismatch.case` held: non-finite signal, hub run-away, tip deflection beyond "
        "0.3 L, a growing oscillation, a sustained one above 1 % of L, or the inputs in a "
        "sustained oscillation over half their amplifier range: an actuator limit cycle), "
        "failed (the plant or controller raised).",
        "",
        "## Cases",
        "",
    ]
    table_metrics = list(dict.fromkeys([*metrics, *METRICS.where("case_table")]))
    md += _case_table(table, params, table_metrics) if len(table) else ["No results."]
    md += [
        "",
        "Metrics of unstable and failed cases are those of the run up to where it stopped. "
        "NaN: never reached (rise time) or never settled into the 2 % band (settling time). "
        "Residual vibration: RMS tip deflection over the last second; definitions in "
        "`studies.metrics`. Every case with every configuration key and metric: "
        "[cases.csv](cases.csv), or `studies.mismatch.load_results(folder)` (a pandas "
        "DataFrame read from [results.parquet](results.parquet)).",
        "",
    ]
    designs = design_comparison(table, params, metrics)
    if designs:
        md += ["## Designs against the exact truth's", "", *designs, ""]
    md += ["## Sensitivity", ""]
    if sensitivity:
        md += [
            "Each report metric against each varied parameter, ok cases only on the lines; "
            "unstable (red x), failed (black square) and never-settled (purple triangle) "
            "cases are marked just above each plot (at their parameter value); the star is "
            "the nominal case. "
            + ("Monte Carlo: every case, the other parameters varying too."
               if study["monte_carlo"]
               else "Categorical parameters are drawn as evenly spaced categories."),
            "",
        ]  # fmt: skip
        for p, rel, what in sensitivity:
            md += [f"### {p.name}", "", f"_{what}._", "", f"![{p.name}]({rel})", ""]
    else:
        md += ["No sensitivity plot: nothing varied, or no case produced metrics.", ""]
    if two_d:
        md += ["## Heat maps", ""]
        md += [
            "Each report metric over the two-parameter grid (ok cases coloured; unstable "
            "and failed cells hatched and named; NaN: never settled).",
            "",
            *[line for m, rel in heatmaps for line in (f"![{metric_header(m)}]({rel})", "")],
        ] if heatmaps else ["No heat map: no case produced metrics.", ""]  # fmt: skip
    elif len(study["grid"]) >= 2:
        md += ["_Heat maps are drawn for two-parameter grids without Monte Carlo sampling only; "
               "this study's combinations are in the case table and cases.csv._", ""]  # fmt: skip
    md += ["## Ranking: which mismatch costs most", "", *_ranking(study, ranking), ""]
    md += ["## Stability boundary", ""]
    if len(boundaries):
        md += [
            METHODS[boundaries.method.iloc[0]],
            "",
            *[f"- {text}" for text in boundaries.text],
            "",
            "As CSV: [stability.csv](stability.csv).",
        ]
    else:
        md += ["Nothing varied: no boundary to look for."]
    md += ["", "## Best, nominal and worst cases", ""]
    md += [
        "Best and worst: the ok cases with the smallest and the largest residual vibration. "
        "Their time histories are the trajectories the runner saved with each case "
        "(`cases/<id>.npz`, `studies.Trajectory.load`); nothing is re-run.",
        "",
    ]
    if roles:
        md += [*_roles_table(roles), ""]
    else:
        md += ["- no case to draw (no completed case and no nominal result)"]
    if summary["figure"] is not None:
        md += [f"![best, nominal and worst](figures/{summary['figure'].name})", ""]
    if summary["rrd"] is not None:
        md += [
            "Rerun recording of the three runs side by side: [summary.rrd](summary.rrd) "
            "(open with `rerun summary.rrd`; runs are named `best`, `nominal`, `worst`).",
            "",
        ]
    elif roles and not recording:
        md += ["- the summary recording was not requested (recording=False)"]
    md += [f"- {note}" for note in summary["notes"]]
    if summary["absent"]:
        md += [f"- the per-case files are not kept with a shipped copy (docs/studies/): "
               f"`python -m studies mismatch {study['name']} --out <this folder's parent>` "
               "regenerates them"]  # fmt: skip
    report = write_atomic(out / "report.md", _markdown(md))
    _log.info("wrote %s", report)
    return report


def _write_sweep_report(
    out: Path,
    study: dict[str, Any],
    table: pd.DataFrame,
    params: list[Parameter],
    recording: bool,
) -> Path:
    """``report.md`` of a study with sweeps: the sweep axes one at a time (tables, figures,
    first degrading and failing levels; :mod:`studies.mismatch.report.sweeps`), the Monte
    Carlo ranking per controller, the cases and the best, nominal and worst runs."""
    from studies.mismatch.report.sweeps import axis_names, sweep_section

    names = axis_names(study, params)
    sweep_md, headline = sweep_section(table, study, out, names)
    mc_md, _ = _monte_carlo_part(table, study, out) if study["monte_carlo"] else (
        ["No Monte Carlo block."], None)  # fmt: skip
    for stale in ("stability.csv",) if not study["monte_carlo"] else ():
        (out / stale).unlink(missing_ok=True)
    # by residual oscillation: a sweep over gravity would make its static sag the "worst"
    pick = "residual_oscillation_m" if "residual_oscillation_m" in table else ranked_metrics()[0]
    roles, summary = _summary_cases(table, params, out, recording, pick)
    metrics = [m for m in study["metrics"] or ranked_metrics() if m in table]

    md = [f"# Study `{study['name']}`", ""]
    md += [study["description"].strip(), ""] if study["description"].strip() else []
    md += ["## Setup", "", *_setup(study), "", "## What varied", "", *_varied(study, params), ""]
    md += ["## Headline", "", *headline, "",
           "_Generated from the results: the axis that degrades each metric at the mildest "
           "listed level, and the first failing level of every axis that fails (method in "
           "the next section)._", ""]  # fmt: skip
    md += ["## Outcomes", "", *_outcomes(table, study), ""]
    md += ["## One imperfection at a time", "", *sweep_md]
    md += ["## All together: Monte Carlo", "", *mc_md]
    md += ["## Cases", ""]
    table_metrics = list(dict.fromkeys([*metrics, *METRICS.where("case_table")]))
    md += _case_table(table, params[:0], table_metrics) if len(table) else ["No results."]
    md += ["", "Case labels and every configuration key: [cases.csv](cases.csv) (columns "
           "`part`, `sweep_key`), or `studies.mismatch.load_results(folder)`.", ""]  # fmt: skip
    md += ["## Best, nominal and worst cases", "",
           "Best and worst: the ok cases with the smallest and the largest "
           f"{metric_label(pick)[0]}.", ""]  # fmt: skip
    if roles:
        md += [*_roles_table(roles, (pick, *ranked_metrics()[1:])), ""]
    if summary["figure"] is not None:
        md += [f"![best, nominal and worst](figures/{summary['figure'].name})", ""]
    if summary["rrd"] is not None:
        md += ["Rerun recording of the three runs: [summary.rrd](summary.rrd).", ""]
    md += [f"- {note}" for note in summary["notes"]]
    report = write_atomic(out / "report.md", _markdown(md))
    _log.info("wrote %s", report)
    return report


def _markdown(lines: list[str]) -> str:
    """The report's text: its lines, no more than one blank line in a row."""
    return re.sub(r"\n{3,}", "\n\n", "\n".join(lines)).rstrip() + "\n"
