"""The targets table of issue 21 item 1: the paper job with its defaults on several rigs.

For every rig, ``python -m studies paper --config RIG`` (both plants, 5 s, the 57 degree
move) and, from its ``summary.json`` and ``runs/*.npz``, per plant: the MPC's settling time
(2 % band), overshoot, peak tip deflection, residual vibration, the number of sign changes
of its motor voltage in the last second (chattering or a limit cycle: a few at most), and
the PI baseline's and the PD baseline's (``controller.kind = "pd"``, the same plant, set
point and duration) peak tip deflections.

Usage::

    python benchmarks/bench_design.py [--out DIR] [--rigs paper,quanser_flexgage,...]
        [-- extra arguments of the paper job]

A sign change is counted between two samples whose motor voltages have opposite signs and
are both beyond 1 % of the run's largest motor voltage (:data:`DEAD_BAND`); the
peak-to-peak motor voltage of the last second is printed beside it.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
RIGS = {
    "paper": None,
    "quanser_flexgage": "quanser_flexgage",
    "quanser_flexgage_0419": "quanser_flexgage_0419",
    "torque_link": str(HERE / "rigs" / "torque_link.toml"),
    "slender_bar": str(HERE / "rigs" / "slender_bar.toml"),
}
#: Dead band of the sign-change count, fraction of the largest |v_m| of the run (the
#: amplifier's limit where the move saturates): 1 %, so the encoder's one-count dither
#: (0.1 V peak to peak on the FLEXGAGE's 15 V amplifier) is not counted as chattering; the
#: table gives its peak-to-peak value beside.
DEAD_BAND = 1.0e-2


def sign_changes(v: np.ndarray, limit: float) -> int:
    """Sign changes of ``v`` (shape (N,)) among the samples with |v| > DEAD_BAND * limit."""
    big = v[np.abs(v) > DEAD_BAND * limit]
    return int(np.count_nonzero(np.diff(np.sign(big)) != 0))


def pd_peak_tip(config: str | None, plant: str, setup: dict) -> float:
    """Peak tip deflection of the PD baseline in the paper job's run, m."""
    from fem_plant.rig import RigSpec
    from studies.build import build_run, simulate_run
    from studies.cli import _rig_file
    from studies.metrics import positioning_metrics
    from studies.run import RunSpec

    rig = RigSpec.paper() if config is None else RigSpec.from_toml(_rig_file(Path(config)))
    run = RunSpec.from_dict(
        {
            "plant": plant,
            "process_modes": setup["process_modes"],
            "truth": rig,
            "predictor": {"n_modes": setup["predictor_modes"], "tip_mass": rig.tip_mass},
            "controller": {"kind": "pd", "Ts": setup["Ts"]},
            "manoeuvre": {
                "set_point_deg": setup["set_point_deg"],
                "duration": setup["closed_loop_duration"],
            },
        }
    )
    traj = simulate_run(build_run(run))
    return float(positioning_metrics(traj, run.theta_ref, rig)["peak_tip_deflection_m"])


def run_rig(name: str, config: str | None, out: Path, extra: list[str]) -> list[dict]:
    """Run the paper job on one rig; one row per plant."""
    from studies import Trajectory

    folder = out / name
    cmd = [sys.executable, "-m", "studies", "paper", "--out", str(folder), "--quiet"]
    if config is not None:
        cmd += ["--config", config]
    done = subprocess.run(cmd + extra, capture_output=True, text=True)
    if done.returncode != 0:
        return [{"rig": name, "plant": "-", "error": done.stderr.strip().splitlines()[-1:]}]
    summary = json.loads((folder / "summary.json").read_text())
    metrics = summary["metrics"]
    rows = []
    for plant in summary["plants"]:
        mpc = metrics.get(f"{plant}/mpc", {})
        pi = metrics.get(f"{plant}/pi", {})
        traj = Trajectory.load(folder / "runs" / f"{plant}_mpc.npz")
        v_m = np.asarray(traj.command_of("v_m"))  # one command per sample, (N,)
        last = slice(-round(1.0 / traj.Ts), None)
        limit = float(np.max(np.abs(v_m))) or 1.0
        rows.append(
            {
                "rig": name,
                "plant": plant,
                "settling_s": mpc.get("settling_time_s"),
                "overshoot_percent": mpc.get("overshoot_percent"),
                "peak_tip_mm": 1e3 * mpc.get("peak_tip_deflection_m", float("nan")),
                "residual_mm": 1e3 * mpc.get("residual_vibration_m", float("nan")),
                "sign_changes_last_s": sign_changes(v_m[last], limit),
                "v_m_ptp_last_s": float(np.ptp(v_m[last])),
                "pi_peak_tip_mm": 1e3 * pi.get("peak_tip_deflection_m", float("nan")),
                "pd_peak_tip_mm": 1e3 * pd_peak_tip(config, plant, summary["setup"]),
                "design": summary["setup"].get("design", ""),
            }
        )
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="results/bench_design")
    parser.add_argument("--rigs", default=",".join(RIGS))
    args, extra = parser.parse_known_args()
    extra = [a for a in extra if a != "--"]
    out = Path(args.out)
    rows = []
    for name in args.rigs.split(","):
        rows += run_rig(name, RIGS[name], out, extra)
    print(
        "| rig | plant | settling (2 %), s | overshoot, % | peak tip, mm | residual, mm "
        "| v_m sign changes, last s | v_m peak to peak, last s, V | PI peak tip, mm "
        "| PD peak tip, mm |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        if "error" in r:
            print(f"| {r['rig']} | - | error: {r['error']} | | | | | | | |")
            continue
        print(
            f"| {r['rig']} | {r['plant']} | {r['settling_s']:.2f} | {r['overshoot_percent']:.3g} "
            f"| {r['peak_tip_mm']:.1f} | {r['residual_mm']:.2g} | {r['sign_changes_last_s']} "
            f"| {r['v_m_ptp_last_s']:.2g} "
            f"| {r['pi_peak_tip_mm']:.1f} | {r['pd_peak_tip_mm']:.1f} |"
        )


if __name__ == "__main__":
    main()
