"""The report's findings: a paragraph generated from the results, with numbers.

It states the outcome counts, the nominal case's settling time and residual vibration, the
range over the ok cases, which parameters degrade the ranked metrics most
(:mod:`.ranking`), the stability boundaries found (:mod:`.stability`) and the unstable
cases that lie off the one-parameter slices.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Sequence
from typing import Any

from studies.mismatch.report._format import _METRIC_NAMES, _fmt, _pct, _ratio
from studies.mismatch.report.parameters import Parameter
from studies.mismatch.report.ranking import RANKED_METRICS
from studies.mismatch.report.rows import _Row, _slice
from studies.mismatch.spec import StudySpec


def _findings(
    spec: StudySpec,
    rows: Sequence[_Row],
    params: Sequence[Parameter],
    ranking: Sequence[dict[str, Any]],
    boundaries: Sequence[dict[str, Any]],
    best: _Row | None,
    worst: _Row | None,
) -> str:
    base = spec.base
    counts = Counter(r.status for r in rows)
    ctrl = base["controller"]
    pred = base["predictor"]
    who = (
        f"the {pred['n_modes']}-mode MPC ({pred['coupling']} coupling, {pred['damping']} damping)"
        if ctrl["kind"] == "mpc"
        else "the PI controller"
    )
    truth = "FEM truth" if base["plant"] == "fem" else f"reduced {base['process_modes']}-mode truth"
    if "plant" in spec.varied_keys:
        truth = "reduced and FEM truths"
    out = [
        f"On the {truth}, {who} was run in {len(rows)} case(s): {counts.get('ok', 0)} ok, "
        f"{counts.get('unstable', 0)} unstable, {counts.get('failed', 0)} failed."
    ]
    if not rows:
        return "No case has a result; there is nothing to report."
    nominal = next((r for r in rows if r.is_nominal), None)
    rv = "residual_vibration_m"
    if nominal is None:
        out.append("The nominal case has no result.")
    elif nominal.status != "ok":
        out.append(f"The nominal case itself is {nominal.status} ({nominal.reason}).")
    else:
        settle = nominal.metric("settling_time_s")
        out.append(
            f"The nominal case settles in {_fmt(settle, 3)} s"
            + (" (it never settles)" if math.isnan(settle) else "")
            + f" with a residual vibration of {_fmt(nominal.metric(rv) * 1e3, 3)} mm and a peak "
            f"tip deflection of {_fmt(nominal.metric('peak_tip_deflection_m') * 1e3, 3)} mm."
        )
    if best is not None and worst is not None and best is not worst:
        text = (
            f"Over the ok cases the residual vibration ranges from "
            f"{_fmt(best.metric(rv) * 1e3, 3)} mm (best: {best.pretty}) to "
            f"{_fmt(worst.metric(rv) * 1e3, 3)} mm (worst: {worst.pretty})"
        )
        if nominal is not None and nominal.status == "ok" and nominal.metric(rv) > 0:
            ratio = worst.metric(rv) / nominal.metric(rv)
            text += f", {_ratio(ratio)} times the nominal"
        out.append(text + ".")
    for metric in RANKED_METRICS:
        entries = [e for e in ranking if e["metric"] == metric]
        if not entries:
            continue
        name = _METRIC_NAMES[metric]
        if spec.monte_carlo:
            e = entries[0]
            if not math.isnan(e["score"]):
                rho, pv = (
                    (e["spearman_rho"], e["p_value"])
                    if e["dependence"] == "value"
                    else (e["spearman_rho_distance"], e["p_value_distance"])
                )
                what = "" if e["dependence"] == "value" else " (its distance from nominal)"
                out.append(
                    f"The {name} correlates most with the {e['parameter']}{what}: Spearman "
                    f"rho = {rho:.2f}, p = {_fmt(pv, 2)}, n = {e['cases']}."
                )
            continue
        ranked = [e for e in entries if not math.isnan(e["worst_degradation_percent"])]
        if not ranked:
            continue
        worse = [e for e in ranked if e["worst_degradation_percent"] > 0]
        better = [e for e in ranked if e["worst_degradation_percent"] <= 0]
        parts = []
        for e in worse[:3]:
            worst_d = e["worst_degradation_percent"]
            if worst_d == math.inf:
                parts.append(f"the {e['parameter']} ({e['worst_status']} at {e['worst_at']})")
            else:
                parts.append(f"the {e['parameter']} ({_pct(worst_d)} at {e['worst_at']})")
        if parts:
            out.append(
                f"The {name} is degraded most by "
                + ", then ".join(parts)
                + " (worst over each parameter's range, one at a time)."
            )
        if better:
            names = ", ".join(f"the {e['parameter']}" for e in better)
            least = ", ".join(
                f"{_pct(e['worst_degradation_percent'])} at {e['worst_at']}" for e in better
            )
            out.append(
                f"No tested value of {names} made the {name} worse than at its nominal "
                f"value (smallest improvement: {least})."
            )
    found = [b for b in boundaries if b["boundary_found"]]
    by_key = {p.key: p for p in params}
    short = f"The {pred['n_modes']}-mode MPC" if ctrl["kind"] == "mpc" else "The PI controller"
    for b in found:
        p = by_key[b["key"]]
        if b["method"] != "slice" or not p.ordered or b["ok_from"] is None:
            out.append(b["text"])
            continue
        sides = [
            f"{b[f'{side}_status']} at {p.format(b[f'first_not_ok_{side}'])} ({side})"
            for side in ("below", "above")
            if b[f"first_not_ok_{side}"] is not None
        ]
        out.append(
            f"{short} stays stable for {p.name} from {p.format(b['ok_from'])} to "
            f"{p.format(b['ok_to'])} ({b['slice']}); first not ok: " + ", ".join(sides) + "."
        )
    if not found and params and counts.get("unstable", 0) == 0:
        out.append("No case was unstable: no stability boundary lies inside the tested ranges.")
    if params and counts.get("unstable", 0) and not spec.monte_carlo:
        on_slices = {r.case_id for p in params for r in _slice(p, params, rows)[0]}
        off = [r for r in rows if r.status == "unstable" and r.case_id not in on_slices]
        if off:
            listed = "; ".join(r.pretty for r in off[:5]) + ("; ..." if len(off) > 5 else "")
            out.append(
                f"{len(off)} unstable case(s) lie off the one-parameter slices, where "
                f"parameters combine: {listed}."
            )
    not_settled = sum(r.status == "ok" and math.isnan(r.metric("settling_time_s")) for r in rows)
    if not_settled:
        out.append(f"{not_settled} ok case(s) never settled into the 2 % band within the run.")
    if counts.get("failed", 0):
        out.append(f"{counts['failed']} case(s) failed (see Outcomes) and are excluded.")
    return " ".join(out)
