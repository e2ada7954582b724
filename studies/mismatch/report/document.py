"""``report.md``: :func:`write_report` writes it and everything it refers to.

The setup and outcome sections are written here; the tables, figures, findings and
summary runs come from the package's other modules (see :mod:`studies.mismatch.report`
for the files written and where each method is defined).
"""

from __future__ import annotations

import json
import logging
import math
import re
from collections import Counter
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from studies.mismatch.report._format import _md_table, _metric_header, _slug
from studies.mismatch.report.figures import _heatmap_figure, _sensitivity_figure
from studies.mismatch.report.findings import _findings
from studies.mismatch.report.parameters import Parameter, study_parameters
from studies.mismatch.report.ranking import RANKED_METRICS, rank_parameters
from studies.mismatch.report.rows import _Row, _rows
from studies.mismatch.report.stability import stability_boundaries
from studies.mismatch.report.summary_runs import _best_worst, _summary_runs
from studies.mismatch.report.tables import (
    _TABLE_EXTRA,
    _case_table,
    _fmt_metric,
    _ranking_lines,
    _varied_lines,
    _write_cases_csv,
    _write_ranking_csv,
    _write_stability_csv,
)
from studies.mismatch.spec import StudySpec

_log = logging.getLogger(__name__)


def _setup_lines(spec: StudySpec, n_cases: int) -> list[str]:
    base = spec.base
    pred, ctrl, man = base["predictor"], base["controller"], base["manoeuvre"]
    truth = (
        "the Exudyn FEM truth"
        if base["plant"] == "fem"
        else (f"the reduced {base['process_modes']}-mode linear truth")
    )
    if base["plant"] == "fem" and base.get("fem_elements"):
        truth += f" ({base['fem_elements']} elements)"
    ctrl_text = (
        f"MPC, Ts = {ctrl['Ts']} s, p = {ctrl['p']}, m = {ctrl['m']}"
        if ctrl["kind"] == "mpc"
        else f"PI (symmetric optimum), Ts = {ctrl['Ts']} s"
    )
    move = (
        "a set-point step"
        if not man["move_time"]
        else f"a quintic move over {man['move_time']} s (previewed)"
    )
    lines = [
        f"- Truth plant: {truth}"
        + (f", with changes {json.dumps(base['truth'])}" if base["truth"] else ""),
        f"- Predictor (nominal): {pred['n_modes']} mode(s), {pred['coupling']} coupling (E1), "
        f"{pred['damping']} damping (G7), assumed tip mass {pred['tip_mass']} kg"
        + (f", errors {json.dumps(pred['errors'])}" if pred["errors"] else ""),
        f"- Controller: {ctrl_text}",
        f"- Manoeuvre: {man['set_point_deg']} deg, {move}, {man['duration']} s simulated, "
        f"measurement noise std {man['noise_std']} V",
        f"- Cases: {n_cases} (the nominal case included)",
    ]
    return lines


def _reason_kind(reason: str) -> str:
    """A reason with its numbers taken out, to group cases that failed the same way."""
    reason = re.sub(r"^aborted at t = \S+ s: ", "", reason)
    return re.sub(r"[-+]?\d[\d.]*(?:[eE][-+]?\d+)?", "#", reason)


def _outcome_lines(rows: Sequence[_Row], missing: int) -> list[str]:
    counts = Counter(r.status for r in rows)
    lines = [
        f"- ok: {counts.get('ok', 0)}, unstable: {counts.get('unstable', 0)}, "
        f"failed: {counts.get('failed', 0)} (of {len(rows)} cases with a result)"
    ]
    if missing:
        lines.append(f"- {missing} case(s) of the study have no result yet (not run)")
    for status in ("unstable", "failed"):
        groups: dict[str, list[str]] = {}
        for r in rows:
            if r.status == status:
                reason = r.reason or "no reason recorded"
                groups.setdefault(_reason_kind(reason), []).append(reason)
        for examples in sorted(groups.values(), key=len, reverse=True):
            lines.append(f"- {status}, {len(examples)} case(s), e.g.: {examples[0][:200]}")
    not_settled = sum(r.status == "ok" and math.isnan(r.metric("settling_time_s")) for r in rows)
    if not_settled:
        lines.append(
            f"- {not_settled} ok case(s) never settled into the 2 % band (settling time NaN)"
        )
    return lines


def write_report(
    spec: StudySpec,
    results: list[dict[str, Any]],
    out_dir: str | Path,
    *,
    recording: bool = True,
) -> Path:
    """Write a study's report (``report.md``, CSV tables, figures, summary recording).

    Parameters
    ----------
    spec : StudySpec
        The study.
    results : list of dict
        Its case results (:func:`studies.mismatch.run_study`), normally one per case of
        ``spec.cases()``; cases without a result are counted as not run.
    out_dir : str or Path
        The study's results folder (``results/<study>/``); created if missing.
    recording : bool, default True
        Re-run the best, nominal and worst cases (:func:`run_case`, which reproduces them)
        and write ``summary.rrd`` and ``figures/summary_runs.png``.

    Returns
    -------
    Path
        The path of ``report.md``.

    Notes
    -----
    ``report.md`` holds, in order: the title and description; the setup (truth, nominal
    predictor, controller, manoeuvre); what varied (values or distributions, nominal
    values); the findings, a paragraph generated from the results with numbers; the
    outcomes (ok / unstable / failed counts, grouped reasons, never-settled count); the
    case table (varied values, status, the study's metrics plus rise time, overshoot and
    peak voltages, lengths in mm); sensitivity plots; heat maps (two-parameter grids);
    the ranking; the stability boundary; the best, nominal and worst cases with their
    time histories and the recording. The methods (slices, ranking, stability boundary,
    best and worst) are described in the docstrings of the modules that implement them
    (:mod:`.rows`, :mod:`.ranking`, :mod:`.stability`, :mod:`.summary_runs`) and in
    the report's text.
    Existing ``figures/*.png`` are replaced.
    """
    out = Path(out_dir)
    figures = out / "figures"
    figures.mkdir(parents=True, exist_ok=True)
    rows = _rows(spec, results)
    params = study_parameters(spec, results)
    spec_ids = {c.case_id for c in spec.cases()}
    missing = len(spec_ids - {r.case_id for r in rows})
    table_metrics = list(dict.fromkeys([*spec.metrics, *_TABLE_EXTRA]))

    # --- CSV
    _write_cases_csv(out / "cases.csv", spec, rows)
    ranking = rank_parameters(spec, results) if params and rows else []
    _write_ranking_csv(out / "ranking.csv", ranking)
    boundaries = stability_boundaries(spec, results) if params and rows else []
    _write_stability_csv(out / "stability.csv", boundaries)

    # --- figures
    for stale in figures.glob("*.png"):
        stale.unlink()
    sensitivity: list[tuple[Parameter, str, str]] = []
    plotted = [r for r in rows if r.metrics or r.status != "ok"]
    if params and any(r.metrics for r in rows):
        for p in params:
            path = figures / f"sensitivity_{_slug(p.key)}.png"
            what = _sensitivity_figure(spec, p, params, plotted, spec.metrics, path)
            sensitivity.append((p, f"figures/{path.name}", what))
    heatmaps: list[tuple[str, str]] = []
    if len(spec.grid) == 2 and not spec.monte_carlo and len(params) == 2 and rows:
        px, py = params
        if any(r.metrics for r in rows):
            for metric in spec.metrics:
                path = figures / f"heatmap_{metric}.png"
                _heatmap_figure(spec, px, py, rows, metric, path)
                heatmaps.append((metric, f"figures/{path.name}"))

    # --- best / nominal / worst
    best, worst = _best_worst(rows)
    nominal = next((r for r in rows if r.is_nominal), None)
    roles: dict[str, _Row] = {}
    if best is not None:
        roles["best"] = best
    if nominal is not None and nominal.status != "failed":
        roles["nominal"] = nominal
    if worst is not None:
        roles["worst"] = worst
    summary = _summary_runs(roles, out, figures, recording)

    # --- markdown
    md: list[str] = [f"# Mismatch study `{spec.name}`", ""]
    if spec.description:
        md += [spec.description.strip(), ""]
    md += ["## Setup", "", *_setup_lines(spec, len(spec_ids)), ""]
    md += ["## What varied", "", *_varied_lines(spec, params), ""]
    md += [
        "## Findings",
        "",
        _findings(spec, rows, params, ranking, boundaries, best, worst),
        "",
        "_This paragraph is generated from the results._",
        "",
    ]
    md += ["## Outcomes", "", *_outcome_lines(rows, missing), ""]
    md += [
        "Status: ok (completed, not diverging), unstable (a divergence criterion of "
        "`studies.mismatch.case` held: non-finite signal, hub run-away, tip deflection beyond "
        "0.3 L, a growing oscillation, or a sustained one above 1 % of L), failed (the plant "
        "or controller raised).",
        "",
    ]
    md += ["## Cases", ""]
    md += _case_table(rows, params, table_metrics) if rows else ["No results."]
    md += [
        "",
        "Metrics of unstable and failed cases are those of the run up to where it stopped. "
        "NaN: never reached (rise time) or never settled into the 2 % band (settling time). "
        "Residual vibration: RMS tip deflection over the last second; definitions in "
        "`studies.metrics`. Every case with all metrics: [cases.csv](cases.csv); one result "
        "file per case under `cases/`.",
        "",
    ]
    md += ["## Sensitivity", ""]
    if sensitivity:
        md += [
            "Each report metric against each varied parameter, ok cases only on the lines; "
            "unstable (red x), failed (black square) and never-settled (purple triangle) "
            "cases are marked just above each plot (at their parameter value); the star is "
            "the nominal case. "
            + (
                "Monte Carlo: every case, the other parameters varying too."
                if spec.monte_carlo
                else "Categorical parameters are drawn as evenly spaced categories."
            ),
            "",
        ]
        for p, rel, what in sensitivity:
            md += [f"### {p.name}", "", f"_{what}._", "", f"![{p.name}]({rel})", ""]
    else:
        md += ["No sensitivity plot: nothing varied, or no case produced metrics.", ""]
    if len(spec.grid) == 2 and not spec.monte_carlo:
        md += ["## Heat maps", ""]
        if heatmaps:
            md += [
                "Each report metric over the two-parameter grid (ok cases coloured; unstable "
                "and failed cells hatched and named; NaN: never settled).",
                "",
            ]
            for metric, rel in heatmaps:
                md += [f"![{_metric_header(metric)}]({rel})", ""]
        else:
            md += ["No heat map: no case produced metrics.", ""]
    elif len(spec.grid) > 2 or (len(spec.grid) == 2 and spec.monte_carlo):
        md += [
            "_Heat maps are drawn for two-parameter grids without Monte Carlo sampling only; "
            "this study's combinations are in the case table and cases.csv._",
            "",
        ]
    md += ["## Ranking: which mismatch costs most", "", *_ranking_lines(spec, ranking), ""]
    md += ["## Stability boundary", ""]
    if boundaries:
        md += [
            (
                "Method: Monte Carlo, marginal: for each parameter, the unstable samples "
                "closest to the nominal value on each side, and the span of the ok samples; "
                "the other parameters vary at the same time."
                if spec.monte_carlo
                else "Method: along each parameter with the others at nominal (or the closest "
                "grid values), starting at the nominal value and going outwards, the interval "
                "of tested values over which every case was ok, and the first value on each "
                "side that was not. The true boundary lies between that value and the last ok "
                "one; the grid's spacing bounds its precision."
            ),
            "",
        ]
        md += [f"- {b['text']}" for b in boundaries]
        md += ["", "As CSV: [stability.csv](stability.csv)."]
    else:
        md += ["Nothing varied: no boundary to look for."]
    md += ["", "## Best, nominal and worst cases", ""]
    md += [
        "Best and worst: the ok cases with the smallest and the largest residual vibration. "
        "They are re-run from their configurations (a case is a pure function of it) to "
        "record their trajectories.",
        "",
    ]
    role_rows = [
        [role, r.pretty, f"[{r.case_id}](cases/{r.case_id}.json)", r.status]
        + [_fmt_metric(r, m) for m in RANKED_METRICS]
        for role, r in roles.items()
    ]
    if role_rows:
        md += _md_table(
            ["role", "case", "id", "status", *[_metric_header(m) for m in RANKED_METRICS]],
            role_rows,
        )
        md.append("")
    for role, (stored, again, status) in summary["rerun"].items():
        if not (math.isfinite(stored) and math.isfinite(again)):
            continue
        if not math.isclose(stored, again, rel_tol=1e-6, abs_tol=1e-12):
            md.append(
                f"- Note: the re-run of the {role} case gave residual vibration "
                f"{again * 1e3:.4g} mm ({status}) against the stored {stored * 1e3:.4g} mm."
            )
    if summary["figure"] is not None:
        md += [f"![best, nominal and worst](figures/{summary['figure'].name})", ""]
    if summary["rrd"] is not None:
        md += [
            "Rerun recording of the three runs side by side: [summary.rrd](summary.rrd) "
            "(open with `rerun summary.rrd`; runs are named `best`, `nominal`, `worst`).",
            "",
        ]
    md += [f"- {note}" for note in summary["notes"]]
    report = out / "report.md"
    report.write_text("\n".join(md).rstrip() + "\n")
    _log.info("wrote %s", report)
    return report
