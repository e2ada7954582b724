"""The best, nominal and worst cases, re-run for ``summary.rrd`` and ``summary_runs.png``.

*Best* and *worst* cases: the ok cases with the smallest and the largest residual
vibration (``residual_vibration_m``, RMS tip deflection over the last second). They are
re-run (a case is a pure function of its configuration) for ``summary.rrd``, whose runs
are named ``best``, ``nominal`` and ``worst`` (one key part each: the recording colours
runs by their last key part, so ``best/mpc`` etc. would all get the MPC colour); a re-run
whose residual vibration differs from the stored one by more than 1e-6 (relative) is
noted in the report. Not to be confused with :mod:`studies.recording`, which writes the
recording.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from studies.mismatch.case import build_case, run_case
from studies.mismatch.report.figures import _runs_figure
from studies.mismatch.report.rows import _Row

_log = logging.getLogger(__name__)


def _best_worst(rows: Sequence[_Row]) -> tuple[_Row | None, _Row | None]:
    ranked = [
        r for r in rows if r.status == "ok" and math.isfinite(r.metric("residual_vibration_m"))
    ]
    if not ranked:
        return None, None
    best = min(ranked, key=lambda r: r.metric("residual_vibration_m"))
    worst = max(ranked, key=lambda r: r.metric("residual_vibration_m"))
    return best, worst


def _summary_runs(
    roles: dict[str, _Row], out: Path, figures: Path, do_recording: bool
) -> dict[str, Any]:
    """Re-run the summary cases; write the recording and the time-history figure."""
    info: dict[str, Any] = {"rrd": None, "figure": None, "notes": [], "rerun": {}}
    if not roles:
        info["notes"].append("no case to re-run (no completed case and no nominal result)")
        return info
    if not do_recording:
        info["notes"].append("the summary recording was not requested (recording=False)")
        return info
    trajectories: dict[str, Any] = {}
    reruns: dict[str, tuple[dict[str, Any], Any]] = {}
    for role, row in roles.items():
        if row.case_id not in reruns:
            try:
                _log.info("re-running the %s case %s for the summary recording", role, row.case_id)
                reruns[row.case_id] = run_case(
                    row.config, return_trajectory=True, shape_interval=0.02
                )
            except Exception as exc:  # a report must not die on one re-run
                info["notes"].append(f"re-running the {role} case failed: {exc}")
                continue
        result, traj = reruns[row.case_id]
        stored, again = row.metric("residual_vibration_m"), math.nan
        if result.get("metrics"):
            again = float(result["metrics"].get("residual_vibration_m", math.nan))
        info["rerun"][role] = (stored, again, result.get("status"))
        if traj.time.size >= 2:
            trajectories[role] = (row.pretty, traj)
    if not trajectories:
        info["notes"].append("no re-run produced a trajectory to record")
        return info
    runs_figure = figures / "summary_runs.png"
    _runs_figure(trajectories, runs_figure)
    info["figure"] = runs_figure
    try:
        from studies.recording import write_recording

        first = next(iter(roles.values()))
        rig = build_case(first.config)["truth"]
        set_points = {roles[r].config["manoeuvre"]["set_point_deg"] for r in trajectories}
        set_point = math.radians(set_points.pop()) if len(set_points) == 1 else None
        # Run keys are the roles alone: write_recording colours runs by their last key part
        # ("mpc", "pi", ...), which would give all three the same colour.
        info["rrd"] = write_recording(
            out / "summary.rrd",
            {role: traj for role, (_, traj) in trajectories.items()},
            rig,
            set_point=set_point,
            recording_id=f"summary-{out.name}",
        )
    except Exception as exc:
        info["notes"].append(f"writing the summary recording failed: {type(exc).__name__}: {exc}")
    return info
