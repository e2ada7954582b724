"""What the films' mass and stiffness do to the paper's rig (docs/modeling.md I6).

Run ``python benchmarks/bench_film_mechanics.py`` (about 2 minutes on 2 cores; ``--quick``
skips the closed-loop runs, ``--repeats`` sets the timing repeats). It prints its figures;
it is not a test. Sections:

1. the layered sections of the paper's rig (RigSpec.paper() with ``film_mechanics``) and
   the films' coefficients, against G3 / G4;
2. clamped and free-hub frequencies: bare beam and layered beam, exact (the stepped-beam
   transfer matrices), the FEM (16 elements) and the reduced model (own modes and the
   uniform Ritz basis);
3. the static gains at 200 V on the actuator (clamped hub), split into what each part of
   the film model does: stiffness and mass with G3/G4's coefficients, the consistent arms,
   the sensor's reading of the actuator's extension;
4. the paper's positioning (57 degrees, 5 s, MPC p = 70, m = 5 on the 1-mode predictor,
   and the PI) on the FEM truth with film mechanics, with the nominal predictor (films
   ignored, the paper's) and with predictors that know the films;
5. the FEM's real-time factor at 16 elements with the films on and off (5 s of the 40 V
   motor step, 0.01 s ``step`` calls, best of ``--repeats``; target >= 8x with every
   imperfection on, ISSUE 14), with the machine's load.
"""

from __future__ import annotations

import argparse
import math
import os
import time

from fem_plant import FemPlant, RigSpec
from reduced_model import AssumedModesModel, CantileverStatics
from reduced_model.stepped_beam import SteppedBeam
from studies import positioning_metrics, simulate
from studies.controllers import make_mpc, make_pi

TS = 0.01  # s (G5)
SET_POINT = math.radians(57.0)  # rad (G8)
V_P = 200.0  # V, Fig. 5's actuator step
OUTPUTS = ("tip_deflection", "v_oc")


def _pct(x: float) -> str:
    return f"{100 * x:+.2g}%"


def sections(rig: RigSpec) -> None:
    bare = rig.beam
    print("1. Layered sections (film_mechanics = true) and the films' coefficients")
    print(f"{'segment (m)':>16} {'films':>18} {'rho A kg/m':>10} {'x bare':>6} {'EI N m^2':>9} "
          f"{'x bare':>6} {'EA MN':>7} {'y_n mm':>7}")
    for s in rig.sections():
        print(
            f"{s.start:7.3f}-{s.end:<7.3f} {'+'.join(s.films) or 'beam':>18} "
            f"{s.mass_per_length:10.4f} {s.mass_per_length / bare.mass_per_length:6.3f} "
            f"{s.bending_stiffness:9.4f} {s.bending_stiffness / bare.bending_stiffness:6.3f} "
            f"{1e-6 * s.axial_stiffness:7.3f} {1e3 * s.neutral_axis:7.4f}"
        )
    coupling = rig.film_coupling()
    g3, g4 = rig.actuator_moment_per_volt, rig.sensor_volts_per_radian
    for c in coupling.actuator:
        print(f"actuator {c.start:.3f}-{c.end:.3f} m: c_a = {c.coefficient:.4e} N m/V "
              f"(G3 {g3:.4e}: x {c.coefficient / g3:.4f})")
    for c in coupling.sensor:
        print(f"sensor   {c.start:.3f}-{c.end:.3f} m: s_c = {c.coefficient:.4f} V/rad "
              f"(G4 {g4:.4f}: x {c.coefficient / g4:.4f})")
    ft = coupling.sensor_feedthrough
    print(f"sensor feedthrough from v_p (actuator's extension): {ft:.4e} V/V = "
          f"{1e3 * V_P * ft:.4f} mV at {V_P:g} V")


def frequencies(rig: RigSpec) -> None:
    nominal = rig.replace(film_mechanics=False)
    print("\n2. Frequencies (rad/s): bare beam vs layered films")
    for hub in ("clamped", "free"):
        ref_bare = SteppedBeam.from_rig(nominal).frequencies(4, hub)
        ref = SteppedBeam.from_rig(rig).frequencies(4, hub)
        fem = FemPlant(rig).natural_frequencies(hub, 4)
        print(f"  hub {hub}")
        print(f"{'':>26}" + "".join(f"{'mode ' + str(i + 1):>21}" for i in range(4)))
        print(f"{'bare beam (exact)':>26}" + "".join(f"{w:21.4f}" for w in ref_bare))
        print(f"{'films, exact stepped beam':>26}" + "".join(
            f"{w:12.4f} ({100 * (w / b - 1):+5.1f}%)" for w, b in zip(ref, ref_bare, strict=True)))
        print(f"{'films, FEM 16 el.':>26}" + "".join(
            f"{w:11.4f} ({_pct(w / r - 1)})" for w, r in zip(fem, ref, strict=True)))
        for basis, n in (("own", 1), ("own", 2), ("own", 4), ("uniform", 1), ("uniform", 4),
                         ("uniform", 16)):
            w = AssumedModesModel(rig, n, basis=basis).natural_frequencies(hub)[:4]
            label = f"films, reduced {basis} N={n}"
            print(f"{label:>26}" + "".join(
                f"{x:11.4f} ({_pct(x / r - 1)})" for x, r in zip(w, ref, strict=False)))


def static_gains(rig: RigSpec) -> None:
    nominal = rig.replace(film_mechanics=False)
    print(f"\n3. Static response to {V_P:g} V on the actuator, hub clamped (closed form; FEM)")
    act, sen, length = rig.actuator, rig.sensor, rig.beam.length
    segments = rig.sections()
    ei = {s.start: s.bending_stiffness for s in segments}
    coupling, g3 = rig.film_coupling(), nominal.film_coupling()

    def response(actuator_c, sensor_cs, ei_of, feedthrough: float) -> tuple[float, float]:
        # The pair bends only the actuator's segments: kappa = -c / EI on each.
        tip = 0.0
        slope = {}
        for c in actuator_c:
            kappa = -c.coefficient * V_P / ei_of(c.start)
            tip += kappa * (c.end - c.start) * (length - 0.5 * (c.start + c.end))
            slope[c.start] = kappa * (c.end - c.start)
        v_oc = 0.0
        for c in sensor_cs:
            # slope difference over [c.start, c.end] from the actuated pieces inside it
            inside = sum(v for x, v in slope.items() if c.start <= x < c.end)
            v_oc += c.coefficient * inside
        return tip, v_oc + feedthrough * V_P

    def split(cs, starts):  # G4's one sensor segment, cut at the section breaks
        out = []
        for c in cs:
            cuts = [x for x in starts if c.start <= x < c.end]
            for a, b in zip(cuts, [*cuts[1:], c.end], strict=True):
                out.append(type(c)(a, b, c.coefficient))
        return out

    starts = sorted(ei)
    cases = [
        ("G3/G4, massless films (paper)", g3.actuator, g3.sensor,
         lambda x: rig.beam.bending_stiffness, 0.0),
        ("+ film stiffness (G3/G4 arms)", g3.actuator, split(g3.sensor, starts),
         lambda x: ei[x], 0.0),
        ("+ arms from the neutral axis", coupling.actuator, coupling.sensor, lambda x: ei[x], 0.0),
        ("+ actuator's extension (I6)", coupling.actuator, coupling.sensor, lambda x: ei[x],
         coupling.sensor_feedthrough),
    ]
    print(f"{'':>32} {'tip (mm)':>10} {'v_oc (mV)':>10}")
    for label, a, s, ei_of, ft in cases:
        tip, v_oc = response(a, s, ei_of, ft)
        print(f"{label:>32} {1e3 * tip:10.4f} {1e3 * v_oc:10.4f}")
    exact = V_P * CantileverStatics(rig).response(OUTPUTS)
    fem = V_P * FemPlant(rig, drive="prescribed").linearized("clamped", OUTPUTS).static_gain()[:, 1]
    print(f"{'CantileverStatics (I6)':>32} {1e3 * exact[0]:10.4f} {1e3 * exact[1]:10.4f}")
    print(f"{'FEM 16 el., linearized K^-1 B':>32} {1e3 * fem[0]:10.4f} {1e3 * fem[1]:10.4f}")
    print(f"  (the film mass does not enter the static response; {act.length:g} m actuator, "
          f"{sen.length:g} m sensor)")


def closed_loop(truth: RigSpec, design: RigSpec, label: str, n_modes: int = 1,
                corrected: bool = False, **mpc_options: object) -> None:
    model = AssumedModesModel(design, n_modes, static_correction=corrected)
    mpc = make_mpc(design, model.discretize(TS), p=70, m=5, **mpc_options)
    pi = make_pi(design, TS)
    reference = [design.hub.encoder_gain * SET_POINT, 0.0]
    for name, ctrl in (("MPC", mpc), ("PI", pi)):
        if name == "PI" and (n_modes != 1 or corrected or mpc_options):
            continue
        t0 = time.perf_counter()
        run = simulate(FemPlant(truth), ctrl, reference, duration=5.0, Ts=TS)
        wall = time.perf_counter() - t0
        if run.error:
            print(f"{label} {name}: FAILED {run.error}")
            continue
        m = positioning_metrics(run, SET_POINT, truth.amplifier)
        print(
            f"{label + ' ' + name:>44} {m['settling_time_s']:8.3f} {m['overshoot_percent']:9.4f} "
            f"{1e3 * m['peak_tip_deflection_m']:9.3f} {1e3 * m['residual_vibration_m']:10.5f} "
            f"{1e3 * m['residual_oscillation_m']:10.5f} "
            f"{m['peak_v_p_V']:7.1f} {m['clip_count']:5d} {wall:6.1f}"
        )


def closed_loops(rig: RigSpec) -> None:
    nominal = rig.replace(film_mechanics=False)
    print("\n4. Positioning to 57 degrees on the FEM truth, 5 s (paper's MPC and PI)")
    print(f"{'truth / controller':>44} {'settle s':>8} {'overshoot':>9} {'peak tip':>9} "
          f"{'resid. mm':>10} {'osc. mm':>10} {'|v_p|max':>7} {'clip':>5} {'wall':>6}")
    closed_loop(nominal, nominal, "bare truth, nominal (paper job)")
    closed_loop(rig, nominal, "film truth, nominal")
    closed_loop(rig, rig, "film truth, knows films")
    closed_loop(rig, rig, "film truth, knows films, corrected", corrected=True)
    closed_loop(rig, rig, "film truth, knows films, N=2, corr.", n_modes=2, corrected=True)
    # G6's v_oc scale (0.03 V) was chosen on the bare rig (docs/controller.md); twice it:
    closed_loop(rig, rig, "film truth, knows films, v_oc scale 0.06", output_scale=(0.3958, 0.06))
    closed_loop(nominal, nominal, "bare truth, nominal, v_oc scale 0.06",
                output_scale=(0.3958, 0.06))


def speed(rig: RigSpec, repeats: int) -> None:
    load = os.getloadavg()
    print(f"\n5. FEM speed, 16 elements, 5 s of the 40 V motor step, dt = {TS} s "
          f"(best of {repeats}, the two rigs interleaved; load average {load[0]:.2f} "
          f"{load[1]:.2f} {load[2]:.2f})")
    n_steps = round(5.0 / TS)
    plants = {
        "films off": FemPlant(rig.replace(film_mechanics=False)),
        "films on": FemPlant(rig),
    }
    best = dict.fromkeys(plants, math.inf)
    for _ in range(repeats):
        for label, plant in plants.items():
            plant.reset()
            t0 = time.perf_counter()
            for _ in range(n_steps):
                plant.step([40.0, 0.0], TS)
            best[label] = min(best[label], time.perf_counter() - t0)
    for label, plant in plants.items():
        stats = plant.solver_statistics()
        factor = 5.0 / best[label]
        print(f"  {label:>9}: {best[label]:6.3f} s wall, real-time factor {factor:5.1f} "
              f"({'PASS' if factor >= 8.0 else 'FAIL'} against >= 8); "
              f"{stats['newton_iterations']} Newton iterations, {stats['jacobians']} Jacobians")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="skip the closed-loop runs")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    rig = RigSpec.paper().replace(film_mechanics=True)
    sections(rig)
    frequencies(rig)
    static_gains(rig)
    if not args.quick:
        closed_loops(rig)
    speed(rig, args.repeats)


if __name__ == "__main__":
    main()
