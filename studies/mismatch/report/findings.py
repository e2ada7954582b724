"""The report's findings: one paragraph generated from the results, with numbers."""

from __future__ import annotations

import math
from typing import Any

import pandas as pd

from studies.metrics import METRICS
from studies.mismatch.dataset import STATUSES
from studies.mismatch.report.analysis import best_and_worst, case_slice, pretty, ranked_metrics
from studies.mismatch.report.parameters import Parameter
from studies.mismatch.report.text import fmt, pct, plant_text, ratio
from studies.registry import CONTROLLERS, PLANTS

__all__ = ["findings"]


def findings(
    study: dict[str, Any],
    table: pd.DataFrame,
    params: list[Parameter],
    ranking: pd.DataFrame,
    boundaries: pd.DataFrame,
) -> str:
    """The findings paragraph: outcome counts; the nominal case's settling time, residual
    vibration and peak tip deflection; the range of the residual vibration over the ok
    cases (best, worst, times the nominal); which parameters degrade the ranked metrics
    most (or correlate most, Monte Carlo); the stability boundaries found; the unstable
    cases off the one-parameter slices; the never-settled and failed counts."""
    base = study["base"]
    counts = table.status.value_counts()
    pred = base["predictor"]
    entry = CONTROLLERS.get(base["controller"].get("kind"))
    noun = entry.noun if entry is not None else str(base["controller"].get("kind"))
    if entry is None or entry.uses_model:  # designed on the predictor's model: name it
        who = (
            f"the {pred['n_modes']}-mode {noun} ({pred['coupling']} coupling, "
            f"{pred['damping']} damping)"
        )
        short = f"The {pred['n_modes']}-mode {noun}"
    else:
        who, short = f"the {noun}", f"The {noun}"
    truth = plant_text(base, "noun")
    if "plant" in study["varied_keys"]:
        kinds = [PLANTS.get(v) for v in study["grid"].get("plant", [])]
        shorts = [k.short if k is not None else "?" for k in kinds]
        truth = " and ".join(shorts) + " truths" if shorts else "truths"
    if table.empty:
        return "No case has a result; there is nothing to report."
    out = [
        f"On the {truth}, {who} was run in {len(table)} case(s): "
        + ", ".join(f"{counts.get(s, 0)} {s}" for s in STATUSES)
        + "."
    ]
    nominal = table[table.nominal.astype(bool)]
    rv = "residual_vibration_m"
    nom = nominal.iloc[0] if not nominal.empty else None
    if nom is None:
        out.append("The nominal case has no result.")
    elif nom["status"] != "ok":
        out.append(f"The nominal case itself is {nom['status']} ({nom['reason']}).")
    else:
        settle = nom["settling_time_s"]
        out.append(
            f"The nominal case settles in {fmt(settle, 3)} s"
            + (" (it never settles)" if math.isnan(settle) else "")
            + f" with a residual vibration of {fmt(nom[rv] * 1e3, 3)} mm and a peak tip "
            f"deflection of {fmt(nom['peak_tip_deflection_m'] * 1e3, 3)} mm."
        )
    best, worst = best_and_worst(table)
    if best is not None and worst is not None and best.name != worst.name:
        text = (
            f"Over the ok cases the residual vibration ranges from {fmt(best[rv] * 1e3, 3)} mm "
            f"(best: {pretty(best, params)}) to {fmt(worst[rv] * 1e3, 3)} mm (worst: "
            f"{pretty(worst, params)})"
        )
        if nom is not None and nom["status"] == "ok" and nom[rv] > 0:
            text += f", {ratio(worst[rv] / nom[rv])} times the nominal"
        out.append(text + ".")
    for metric in ranked_metrics() if len(ranking) else ():
        entries = ranking[ranking.metric == metric]
        name = METRICS[metric].label
        if study["monte_carlo"]:
            e = entries.iloc[0] if len(entries) else None
            if e is not None and not math.isnan(e["score"]):
                by_value = e["dependence"] == "value"
                rho = e["spearman_rho"] if by_value else e["spearman_rho_distance"]
                pv = e["p_value"] if by_value else e["p_value_distance"]
                what = "" if by_value else " (its distance from nominal)"
                out.append(
                    f"The {name} correlates most with the {e['parameter']}{what}: Spearman "
                    f"rho = {rho:.2f}, p = {fmt(pv, 2)}, n = {e['cases']}."
                )
            continue
        ranked = entries[entries.worst_degradation_percent.notna()]
        worse = ranked[ranked.worst_degradation_percent > 0].head(3)
        better = ranked[ranked.worst_degradation_percent <= 0]
        parts = [
            f"the {e['parameter']} ("
            + (e["worst_status"] if e["worst_degradation_percent"] == math.inf
               else pct(e["worst_degradation_percent"]))
            + f" at {e['worst_at']})"
            for _, e in worse.iterrows()
        ]  # fmt: skip
        if parts:
            out.append(
                f"The {name} is degraded most by " + ", then ".join(parts)
                + " (worst over each parameter's range, one at a time)."
            )  # fmt: skip
        if len(better):
            names = ", ".join(f"the {p}" for p in better.parameter)
            least = ", ".join(
                f"{pct(e['worst_degradation_percent'])} at {e['worst_at']}"
                for _, e in better.iterrows()
            )
            out.append(
                f"No tested value of {names} made the {name} worse than at its nominal "
                f"value (smallest improvement: {least})."
            )
    by_key = {p.key: p for p in params}
    found = boundaries[boundaries.boundary_found.astype(bool)] if len(boundaries) else boundaries
    for _, b in found.iterrows():
        p = by_key[b["key"]]
        if b["method"] != "slice" or not p.ordered or pd.isna(b["ok_from"]):
            out.append(b["text"])
            continue
        sides = [
            f"{b[f'{side}_status']} at {p.format(b[f'first_not_ok_{side}'])} ({side})"
            for side in ("below", "above")
            if not pd.isna(b[f"first_not_ok_{side}"])
        ]
        out.append(
            f"{short} stays stable for {p.name} from {p.format(b['ok_from'])} to "
            f"{p.format(b['ok_to'])} ({b['slice']}); first not ok: " + ", ".join(sides) + "."
        )
    n_unstable = int(counts.get("unstable", 0))
    if not len(found) and params and not n_unstable:
        out.append("No case was unstable: no stability boundary lies inside the tested ranges.")
    if params and n_unstable and not study["monte_carlo"]:
        on_slices = set().union(*(case_slice(p, params, table)[0].index for p in params))
        off = table[(table.status == "unstable") & ~table.index.isin(on_slices)]
        if len(off):
            listed = "; ".join(pretty(r, params) for _, r in off.head(5).iterrows())
            out.append(
                f"{len(off)} unstable case(s) lie off the one-parameter slices, where "
                f"parameters combine: {listed}" + ("; ..." if len(off) > 5 else "") + "."
            )
    not_settled = int(((table.status == "ok") & table.settling_time_s.isna()).sum())
    if not_settled:
        out.append(f"{not_settled} ok case(s) never settled into the 2 % band within the run.")
    if counts.get("failed", 0):
        out.append(f"{counts['failed']} case(s) failed (see Outcomes) and are excluded.")
    return " ".join(out)
