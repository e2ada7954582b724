"""The MPC's defaults under plant mismatch (issue 13, section 2): the measured table.

The paper's MPC (1-mode nominal predictor, ``studies.controllers.make_mpc``) on the 4-mode
process whose EI (through E) is -30 .. +30 % or whose J_h is -30 .. +50 % off the
predictor's, the 57 degree move; a +2 V bias on v_m; the paper scenario. Prints, for the
previous defaults (``studies.linear_analysis.previous_defaults_mpc``), the ``robust``
tuning and the default ``balanced`` one (``studies.controllers.TUNINGS``), the largest
|theta - theta_ref| over 3-5 s, and PASS/FAIL of the default against the targets: below
1e-4 rad everywhere, the bias removed, the paper scenario not worse. Run::

    python benchmarks/bench_robustness.py
"""

from __future__ import annotations

from studies._blas import limit_blas_threads

limit_blas_threads()  # one BLAS thread, before numpy is imported (studies._blas)

import numpy as np  # noqa: E402

from fem_plant.rig import RigSpec  # noqa: E402
from reduced_model import AssumedModesModel, LinearPlant  # noqa: E402
from studies.controllers import make_mpc  # noqa: E402
from studies.linear_analysis import previous_defaults_mpc  # noqa: E402

TS = 0.01
THETA_REF = 0.9948  # rad, 57 deg (G8)


def run(ctrl, plant_rig: RigSpec, T: float, bias: float = 0.0) -> dict[str, float]:
    """Closed loop on the 4-mode process of ``plant_rig``; the metrics of the tables."""
    plant = LinearPlant(AssumedModesModel(plant_rig, 4))
    ref = np.array([RigSpec.paper().hub.encoder_gain * THETA_REF, 0.0])
    plant.reset()
    ctrl.reset()
    n = round(T / TS)
    th, tip = np.zeros(n), np.zeros(n)
    y = np.zeros(2)
    for k in range(n):
        u = ctrl.step(y, ref)
        y = plant.step(u + np.array([bias, 0.0]), TS)
        th[k], tip[k] = plant.signals["theta"], plant.signals["tip_deflection"]
    t = TS * np.arange(1, n + 1)
    err = np.abs(th - THETA_REF)
    out = np.flatnonzero(err > 0.02 * THETA_REF)
    return {
        "err_3_5": float(err[(t >= 3.0) & (t <= 5.0)].max()),
        "err_last_s": float(err[t >= T - 1.0].max()),
        "settling_s": float(t[min(out[-1] + 1, n - 1)]) if out.size else 0.0,
        "overshoot_pct": float((th.max() - THETA_REF) / THETA_REF * 100.0),
        "peak_tip_mm": float(np.abs(tip).max() * 1e3),
        "residual_tip_mm": float(np.abs(tip[t >= 2.0]).max() * 1e3),
    }


def main() -> None:
    rig = RigSpec.paper()
    pred = AssumedModesModel(rig, 1).discretize(TS)
    E, J = rig.beam.youngs_modulus, rig.hub.inertia
    plants = [
        (f"EI {e:+.0%}", rig.replace(beam={"youngs_modulus": E * (1 + e)}))
        for e in (-0.3, -0.2, -0.1, 0.1, 0.2, 0.3)
    ]
    plants += [
        (f"J_h {j:+.0%}", rig.replace(hub={"inertia": J * (1 + j)}))
        for j in (-0.3, -0.15, 0.25, 0.5)
    ]
    makers = {
        "previous": previous_defaults_mpc,
        "robust": lambda r, p: make_mpc(r, p, tuning="robust"),
        "current": make_mpc,  # the default tuning, balanced
    }
    print("max |theta - theta_ref| over 3-5 s, rad (4-mode process, nominal 1-mode predictor)")
    print("| plant | previous defaults | robust tuning | balanced tuning (default) |")
    print("|---|---|---|---|")
    worst = {}
    for name, prig in [("nominal", rig), *plants]:
        row = [run(m(rig, pred), prig, 5.0)["err_3_5"] for m in makers.values()]
        worst[name] = row
        print(f"| {name} | " + " | ".join(f"{v:.2e}" for v in row) + " |")
    bias = {k: run(m(rig, pred), rig, 8.0, bias=2.0)["err_last_s"] for k, m in makers.items()}
    print(
        "| +2 V bias on v_m (error over 7-8 s) | "
        + " | ".join(f"{v:.2e}" for v in bias.values())
        + " |"
    )
    print("\nbeyond the set (corners and wider errors; not a target), same metric:")
    print("| plant | previous defaults | robust tuning | balanced tuning (default) |")
    print("|---|---|---|---|")
    for e, j in ((-0.3, 0.5), (0.3, 0.5), (-0.3, -0.3), (0.3, -0.3), (-0.4, 0.0), (0.4, 0.0)):
        prig = rig.replace(beam={"youngs_modulus": E * (1 + e)}, hub={"inertia": J * (1 + j)})
        row = [run(m(rig, pred), prig, 5.0)["err_3_5"] for m in makers.values()]
        print(f"| EI {e:+.0%}, J_h {j:+.0%} | " + " | ".join(f"{v:.2e}" for v in row) + " |")
    paper = {k: run(m(rig, pred), rig, 6.0) for k, m in makers.items()}
    print("\npaper scenario (nominal process, 6 s; residual = max |tip| for t >= 2 s):")
    print("| defaults | settling (2 %) | overshoot | peak tip | residual tip |")
    print("|---|---|---|---|---|")
    for k, m in paper.items():
        print(
            f"| {k} | {m['settling_s']:.2f} s | {m['overshoot_pct']:.3f} % | "
            f"{m['peak_tip_mm']:.1f} mm | {m['residual_tip_mm']:.3f} mm |"
        )
    cur = max(v[-1] for v in worst.values())
    p, c = paper["previous"], paper["current"]
    checks = [
        ("error over 3-5 s < 1e-4 rad on every plant", cur, cur < 1e-4),
        ("+2 V v_m bias removed (error 7-8 s < 1e-4 rad)", bias["current"], bias["current"] < 1e-4),
        ("paper scenario: settling not worse", c["settling_s"], c["settling_s"] <= p["settling_s"]),
        (
            "paper scenario: peak tip not worse",
            c["peak_tip_mm"],
            c["peak_tip_mm"] <= p["peak_tip_mm"],
        ),
        (
            "paper scenario: residual tip not worse",
            c["residual_tip_mm"],
            c["residual_tip_mm"] <= p["residual_tip_mm"],
        ),
        (
            "paper scenario: overshoot not worse",
            c["overshoot_pct"],
            c["overshoot_pct"] <= p["overshoot_pct"],
        ),
    ]
    print("\ntargets (issue 13, section 2):")
    for name, value, ok in checks:
        print(f"  {'PASS' if ok else 'FAIL'}  {name}: {value:.3g}")


if __name__ == "__main__":
    main()
