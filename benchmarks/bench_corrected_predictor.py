"""The paper's MPC on the FEM truth with a statically corrected vs uncorrected predictor.

Run ``python benchmarks/bench_corrected_predictor.py`` (about 20 s per predictor on 2
cores; ``--modes 1 2`` by default, ``--duration 5``). It prints its figures; it is not a
test, and it uses ``studies.simulate`` directly (the shipped study engine has no case key
for the correction yet).

For each predictor (N modes, with and without ``static_correction``): the paper's move to
57 degrees (G8) with the paper's MPC (p = 70, m = 5, the defaults of ``mpc.defaults``) at
Ts = 0.01 s on the default ``FemPlant``; the positioning metrics of ``studies.metrics``
(settling time, overshoot, peak tip deflection, residual vibration = RMS tip deflection
over the last second) and the predictor's error on the sensor voltage: the RMS and the
mean of ``y_hat(k+1|k) - y(k+1)`` for v_oc over the run, and the same during the 200 V
open-loop actuator step of Fig. 5 (the static level the correction targets: mean v_oc
over its last second, predictor's open-loop simulation against the FEM).
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from fem_plant import FemPlant, RigSpec
from reduced_model import AssumedModesModel
from studies import positioning_metrics, simulate
from studies.controllers import make_mpc

TS = 0.01  # s (G5)
SET_POINT = math.radians(57.0)  # rad (G8)


def closed_loop(rig: RigSpec, n_modes: int, corrected: bool, duration: float) -> dict:
    model = AssumedModesModel(rig, n_modes, static_correction=corrected)
    amp = rig.amplifier
    mpc = make_mpc(rig, model.discretize(TS), p=70, m=5)
    reference = [rig.hub.encoder_gain * SET_POINT, 0.0]
    t0 = time.perf_counter()
    run = simulate(FemPlant(rig), mpc, reference, duration=duration, Ts=TS)
    wall = time.perf_counter() - t0
    if run.error:
        raise RuntimeError(run.error)
    metrics = positioning_metrics(run, SET_POINT, amp)
    one_step = run.record["predicted_outputs"][:-1, 0, 1] - run.measurement[1:, 1]  # v_oc, V
    return {
        **metrics,
        "v_oc_pred_rms_V": float(np.sqrt(np.mean(one_step**2))),
        "v_oc_pred_mean_V": float(np.mean(one_step)),
        "v_oc_peak_V": float(np.max(np.abs(run.measurement[:, 1]))),
        "wall_s": wall,
    }


def actuator_step_level(rig: RigSpec, fem_v_oc: float, n_modes: int, corrected: bool) -> float:
    """Mean v_oc over the last second of 5 s of 200 V on the actuator (reduced model), V."""
    from reduced_model import LinearPlant

    plant = LinearPlant(AssumedModesModel(rig, n_modes, static_correction=corrected))
    values = [plant.step([0.0, 200.0], TS)[1] for _ in range(500)]
    return float(np.mean(values[-100:]))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--modes", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--duration", type=float, default=5.0, help="run length, s")
    args = parser.parse_args()
    rig = RigSpec.paper()

    fem = FemPlant(rig)
    fem_values = [fem.step([0.0, 200.0], TS)[1] for _ in range(500)]
    fem_level = float(np.mean(fem_values[-100:]))
    print(f"200 V actuator step, mean v_oc over 4..5 s: FEM {1e3 * fem_level:.3f} mV")
    for n in sorted(set([*args.modes, 4])):
        for corrected in (False, True):
            level = actuator_step_level(rig, fem_level, n, corrected)
            print(
                f"  N = {n} {'corrected  ' if corrected else 'uncorrected'}: "
                f"{1e3 * level:.3f} mV ({100 * (level / fem_level - 1):+.2f} % vs FEM)"
            )

    print(f"\nMPC (p = 70, m = 5) on the FEM, 57 degree move, {args.duration:g} s")
    header = (
        f"{'predictor':>16} {'settle (s)':>10} {'overshoot %':>11} {'peak tip mm':>11} "
        f"{'resid. um':>9} {'v_oc pred RMS mV':>16} {'mean mV':>8} {'wall s':>6}"
    )
    print(header)
    for n in args.modes:
        for corrected in (False, True):
            r = closed_loop(rig, n, corrected, args.duration)
            label = f"N={n} {'corr.' if corrected else 'uncorr.'}"
            print(
                f"{label:>16} {r['settling_time_s']:>10.3f} {r['overshoot_percent']:>11.4f} "
                f"{1e3 * r['peak_tip_deflection_m']:>11.2f} "
                f"{1e6 * r['residual_vibration_m']:>9.3f} "
                f"{1e3 * r['v_oc_pred_rms_V']:>16.4f} {1e3 * r['v_oc_pred_mean_V']:>8.4f} "
                f"{r['wall_s']:>6.1f}"
            )


if __name__ == "__main__":
    main()
