"""How well ``identify`` recovers a rig off its data sheet: issue 23's targets, over noise draws.

Run ``python benchmarks/bench_identification.py`` (about a minute; ``--draws N``,
``--no-static-correction``, ``--coulomb``, ``--sensors gauge,accelerometer``). It prints
its figures and PASS/FAIL against the issue's targets; it is not a test
(tests/test_identification.py and tests/test_identification_arrays.py check a few seeds).

The truth: the paper's rig with the imperfections on (amplifier dynamics
``TYPICAL_AMPLIFIER_DYNAMICS``, I3; the sensor read through 1 Mohm, I7; a 2 ms loop delay,
I1; 16-bit ADCs and the default noise of ``studies.experiment``) and the parameters off the
data sheet: modulus -20 %, damping ratio 3x (0.03), hub inertia +40 %. ``--coulomb`` adds
the typical dry friction (I4), which the linear model does not have. The data sheet: the
paper's rig with the same (known) imperfections. The data: ``run_experiment`` (5 s motor
pulse, 5 s actuator step), one seed per draw. The fit: ``identify`` with its defaults.

Figures per draw: the FEM's first two free-hub frequencies and its first free-hub damping
ratio on the identified rig against the truth's (both from the FEM's linearization), the
hub's inertia and friction against the truth's, and whether each parameter's 95 % interval
holds the truth. ``--sensors`` puts the same truth and data sheet on a rig without films
(no actuator, no ``v_oc``: the motor pulse alone) that reads its beam by ``[[sensors]]``
instead, some of ``gauge`` (a root strain gauge, the docs/rigs.md example's bridge),
``accelerometer`` (at the tip, 1 V per m/s^2), each beside a 4096-count hub encoder
(:data:`ARRAY_SENSORS`); with ``--films`` the paper's films stay (the actuator's step
too), the sensors beside them. Targets: frequencies within 0.5 %, damping within 10 %, inertia and
friction within 2 % (every draw), each interval holding the truth in >= 18 of 20 draws.
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np

from fem_plant.rig import (
    TYPICAL_AMPLIFIER_DYNAMICS,
    TYPICAL_HUB_FRICTION,
    AccelerometerSpec,
    EncoderSpec,
    RigSpec,
    SensorSpec,
    StrainGaugeSpec,
)
from studies.experiment import ExperimentSpec, run_experiment
from studies.identification import fem_free_modes, identify, rig_value

#: The film-less rig's sensors of ``--sensors`` (docs/rigs.md's root gauge; a tip
#: accelerometer of 1 V per m/s^2); a 4096-count encoder is always beside them.
ARRAY_SENSORS: dict[str, SensorSpec] = {
    "gauge": StrainGaugeSpec(
        name="strain_root", position=0.005, gauge_length=0.006, bridge_gain=250.0
    ),
    "accelerometer": AccelerometerSpec(name="a_tip"),
}
ENCODER = EncoderSpec(name="theta_counts", counts_per_rev=4096)


def rigs(
    coulomb: bool, slew: bool = True, sensors: tuple[str, ...] = (), films: bool = False
) -> tuple[RigSpec, RigSpec]:
    """(data sheet, truth); with ``sensors`` (keys of :data:`ARRAY_SENSORS`) read by those
    sensors and the encoder too, without the films unless ``films``."""
    amplifier = dict(TYPICAL_AMPLIFIER_DYNAMICS)
    if not slew:
        amplifier.update(motor_slew_rate=float("inf"), piezo_slew_rate=float("inf"))
    sheet = RigSpec.paper().replace(amplifier=amplifier, sensor={"input_resistance": 1e6})
    if sensors:
        arrays = [*(ARRAY_SENSORS[k] for k in sensors), ENCODER]
        sheet = sheet.replace(sensors=arrays)
        if not films:
            sheet = sheet.replace(actuator=None, sensor=None)
    hub = {"inertia": 0.14 * 1.4, **(TYPICAL_HUB_FRICTION if coulomb else {})}
    truth = sheet.replace(beam={"youngs_modulus": 0.8 * 6.9e10}, damping_ratio=0.03, hub=hub)
    return sheet, truth


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--draws", type=int, default=20)
    parser.add_argument("--no-static-correction", action="store_true")
    parser.add_argument("--coulomb", action="store_true", help="dry hub friction in the truth")
    parser.add_argument("--delay", type=float, default=0.002)
    parser.add_argument(
        "--no-slew", action="store_true", help="amplifiers without a slew limit (lag only)"
    )
    parser.add_argument("--n-modes", type=int, default=None, help="the model's modes")
    parser.add_argument(
        "--sensors", default="", help="a film-less rig read by some of gauge,accelerometer"
    )
    parser.add_argument("--films", action="store_true", help="keep the films with --sensors")
    parser.add_argument(
        "--tests", default="motor,actuator", help="the experiment's tests (motor,actuator)"
    )
    args = parser.parse_args()
    sensors = tuple(k for k in args.sensors.split(",") if k)
    unknown = [k for k in sensors if k not in ARRAY_SENSORS]
    if unknown:
        parser.error(f"--sensors: unknown {unknown}; expected some of {list(ARRAY_SENSORS)}")
    sheet, truth = rigs(args.coulomb, slew=not args.no_slew, sensors=sensors, films=args.films)
    w_true, z_true = fem_free_modes(truth)
    print(
        f"truth: free-hub {w_true[0]:.4f}, {w_true[1]:.4f} rad/s, zeta_1 {z_true[0]:.5f}; "
        f"data sheet free-hub {fem_free_modes(sheet)[0][:2].round(4)} rad/s"
    )
    rows = []
    inside: dict[str, int] = {}
    wall = 0.0
    for seed in range(args.draws):
        tests = tuple(t for t in args.tests.split(",") if t != "actuator" or sheet.has_actuator)
        data = run_experiment(truth, ExperimentSpec(tests=tests, seed=seed, delay=args.delay))
        start = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            extra = {} if args.n_modes is None else {"n_modes": args.n_modes}
            fit = identify(
                data, sheet, static_correction=not args.no_static_correction, **extra
            )
        wall += time.perf_counter() - start
        w, z = fem_free_modes(fit.rig)
        row = {
            "omega_1": w[0] / w_true[0] - 1,
            "omega_2": w[1] / w_true[1] - 1,
            "zeta_1": z[0] / z_true[0] - 1,
            "J_h": fit.value("hub.inertia") / truth.hub.inertia - 1,
            "B_m": fit.value("hub.friction") / truth.hub.friction - 1,
            "E": fit.value("beam.youngs_modulus") / truth.beam.youngs_modulus - 1,
            "k_u": fit.value("hub.torque_constant") / truth.hub.torque_constant - 1,
        }
        rows.append(row)
        for i, p in enumerate(fit.parameters):
            value = 0.0 if p.name.startswith("offset.") else rig_value(truth, p.name)
            inside[p.name] = inside.get(p.name, 0) + int(fit.lower[i] <= value <= fit.upper[i])
        print(
            f"draw {seed:2d}: "
            + ", ".join(f"{k} {100 * v:+.3f} %" for k, v in row.items())
            + "; residual RMS "
            + ", ".join(
                f"{k} {v:.3g} {sheet.output_units.get(k, 'V')}"
                for k, v in fit.residual_rms.items()
            )
        )
    n = len(rows)
    worst = {k: max(abs(r[k]) for r in rows) for k in rows[0]}
    mean = {k: float(np.mean([r[k] for r in rows])) for k in rows[0]}
    print(f"\n{n} draws, fit {wall / n:.2f} s each (2 shared cores)")
    targets = {"omega_1": 0.005, "omega_2": 0.005, "zeta_1": 0.10, "J_h": 0.02, "B_m": 0.02}
    ok = True
    for key in rows[0]:
        target = targets.get(key)
        verdict = "" if target is None else ("PASS" if worst[key] <= target else "FAIL")
        ok &= verdict != "FAIL"
        print(
            f"  {key:8s} worst {100 * worst[key]:.3f} %, mean {100 * mean[key]:+.3f} %"
            + (f"  (target {100 * target:g} %) {verdict}" if target else "")
        )
    need = int(np.ceil(0.9 * n))
    print(f"95 % intervals holding the truth (target >= {need} of {n}):")
    for name, count in inside.items():
        verdict = "PASS" if count >= need else "FAIL"
        ok &= verdict == "PASS"
        print(f"  {name:22s} {count:2d} of {n}  {verdict}")
    print("all targets met" if ok else "some targets missed")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
