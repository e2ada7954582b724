"""Validation of the Exudyn ANCF truth plant against references that do not share its model.

Each test names its reference and why its tolerance is what it is. The whole file runs in
a few seconds on two cores: plants are shared through module fixtures and the dynamic
checks are short.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from scipy.optimize import curve_fit

pytest.importorskip("exudyn")

from fem_plant.plant import FemPlant, PlantError
from fem_plant.rig import RigSpec
from reduced_model import AssumedModesModel, LinearPlant
from reduced_model.modes import clamped_free_roots
from studies.plant import SIGNAL_UNITS, Plant

# Table I of the paper (clamped-free omega_i, rad/s; E5: about 0.015 % below (15)).
TABLE_I = np.array([9.7474, 61.0838, 171.0406, 335.1738])


def closed_form_clamped(rig, n: int = 4) -> np.ndarray:
    """(15): omega_i = sqrt(EI / rho A) * (lambda_i L / L)^2 with lambda_i L from (14)."""
    beam = rig.beam
    c = math.sqrt(beam.bending_stiffness / beam.mass_per_length)
    return c * (np.asarray(clamped_free_roots(n)) / beam.length) ** 2


@pytest.fixture(scope="module")
def plant(paper_rig) -> FemPlant:
    """The default plant of the paper's rig (16 elements, motor drive)."""
    return FemPlant(paper_rig)


@pytest.fixture(scope="module")
def clamped_plant(paper_rig) -> FemPlant:
    """The paper's rig with the hub held at 0 (Table I's boundary condition, E5)."""
    return FemPlant(paper_rig, drive="prescribed")


# ---------------------------------------------------------------------------------------
# Frequencies
# ---------------------------------------------------------------------------------------
def test_clamped_frequencies_match_closed_form_at_default_mesh(plant, paper_rig):
    # Reference: (15) with the roots of (14). Tolerance 0.1 % (the issue's); the 16-element
    # mesh gives 2e-5 % .. 0.021 % (docs/fem_plant.md), so this is not loose by accident.
    omega = plant.natural_frequencies(hub="clamped", n=4)
    np.testing.assert_allclose(omega, closed_form_clamped(paper_rig), rtol=1e-3)
    # Table I's printed values sit 0.015 % below (15) (E5): still within 0.1 %.
    np.testing.assert_allclose(omega, TABLE_I, rtol=1e-3)


def test_clamped_frequency_error_falls_as_elements_double(paper_rig):
    # Reference: (15). Cubic Hermite elements converge like h^4: each doubling must cut
    # every one of the first four errors (by at least 4x, far less than the h^4 rate).
    exact = closed_form_clamped(paper_rig)
    errors = []
    for n in (4, 8, 16, 32):
        omega = FemPlant(paper_rig, n_elements=n).natural_frequencies("clamped", 4)
        errors.append(np.abs(omega / exact - 1.0))
    errors = np.array(errors)
    assert np.all(errors[1:] < errors[:-1] / 4.0), errors


def test_free_hub_frequencies_match_reduced_model(plant, paper_rig):
    # Reference: the assumed-modes model, N = 8, exact coupling (E1), an independent
    # discretization (global modes vs local elements). Tolerance 0.2 % (the issue's);
    # measured agreement is 0.02 % or better.
    model = AssumedModesModel(paper_rig, n_modes=8, coupling="exact")
    np.testing.assert_allclose(
        plant.natural_frequencies(hub="free", n=4),
        model.natural_frequencies(hub="free")[:4],
        rtol=2e-3,
    )
    # E1: the free-hub first mode is 11.575 rad/s, not the printed coupling's ~14.45.
    assert plant.natural_frequencies("free", 1)[0] == pytest.approx(11.575, rel=1e-4)
    printed = AssumedModesModel(paper_rig, n_modes=8, coupling="paper")
    assert printed.natural_frequencies("free")[0] > 1.2 * plant.natural_frequencies("free", 1)[0]


def test_tip_mass_frequencies_match_reduced_model(paper_rig):
    # Reference: assumed modes N = 8 with the tip mass in M. Tolerance 0.5 % (the issue's):
    # clamped-free modes represent the tip mass only approximately, so the reduced model
    # converges from above (measured gap 0.0003 % .. 0.10 % for modes 1..4).
    rig = paper_rig.replace(tip_mass=0.1 * paper_rig.beam.mass)
    fem = FemPlant(rig)
    model = AssumedModesModel(rig, n_modes=8)
    for hub in ("clamped", "free"):
        np.testing.assert_allclose(
            fem.natural_frequencies(hub, 4), model.natural_frequencies(hub)[:4], rtol=5e-3
        )
    # The tip mass must actually be there: it lowers the first clamped mode by ~16 %.
    assert fem.natural_frequencies("clamped", 1)[0] < 0.9 * closed_form_clamped(rig, 1)[0]


def test_hub_radius_moves_the_root_off_the_axis(paper_rig):
    # Reference: the reduced model N = 8 with the same hub radius (its coupling carries the
    # r * int phi term, E1). Tolerance 0.2 % as for the paper's rig; the clamped beam must
    # not notice the radius at all, the free one stiffens (J grows faster than coupling).
    rig = paper_rig.replace(hub={"radius": 0.05}, actuator={"start": 0.06}, sensor={"start": 0.06})
    fem = FemPlant(rig)
    model = AssumedModesModel(rig, n_modes=8)
    for hub in ("clamped", "free"):
        np.testing.assert_allclose(
            fem.natural_frequencies(hub, 4), model.natural_frequencies(hub)[:4], rtol=2e-3
        )
    np.testing.assert_allclose(fem.beam_shape()[0], [0.05, 0.0], atol=1e-12)
    assert fem.natural_frequencies("free", 1)[0] > 11.7  # 11.575 rad/s at radius 0


# ---------------------------------------------------------------------------------------
# Statics
# ---------------------------------------------------------------------------------------
def test_static_tip_load_matches_cantilever_formula(clamped_plant, paper_rig):
    # Reference: P L^3 / (3 EI). Tolerance 0.5 % (the issue's); 0.01 N gives 2.4 mm, where
    # the geometric nonlinearity is ~5e-6 relative (measured), so the check is linear.
    force = 0.01
    clamped_plant.reset(tip_force=force)
    expected = force * paper_rig.beam.length**3 / (3.0 * paper_rig.beam.bending_stiffness)
    assert clamped_plant.signals["tip_deflection"] == pytest.approx(expected, rel=5e-3)
    assert clamped_plant.time == 0.0


def test_constant_piezo_voltage_bends_the_clamped_beam_as_the_moment_pair(clamped_plant, paper_rig):
    # References: the closed form of the G3 moment pair on a cantilever (uniform curvature
    # kappa = -face_sign c_a v_p / EI over the patch, docs/modeling.md R: -7.44 mm at 200 V), the
    # reduced model's static response (N = 8), and the G4 sensor closed form. Tolerance
    # 1 % (the issue's). The voltage is ramped over three first-mode periods (which leaves
    # almost no vibration) and the last period is averaged.
    rig, act, sen = paper_rig, paper_rig.actuator, paper_rig.sensor
    v_p, dt = 200.0, 0.01
    period = 2 * math.pi / clamped_plant.omega_1
    n_ramp, n_hold = round(3 * period / dt), round(period / dt)
    clamped_plant.reset()
    tip, voc = [], []
    for k in range(n_ramp + n_hold):
        clamped_plant.step([0.0, v_p * min(1.0, (k + 1) / n_ramp)], dt)
        if k >= n_ramp:
            tip.append(clamped_plant.signals["tip_deflection"])
            voc.append(clamped_plant.signals["v_oc"])
    kappa = -act.face_sign * rig.actuator_moment_per_volt * v_p / rig.beam.bending_stiffness
    length = rig.beam.length
    tip_cf = kappa * (act.length**2 / 2 + act.length * (length - act.end))

    def slope(x: float) -> float:
        return kappa * (min(max(x, act.start), act.end) - act.start)

    voc_cf = -sen.face_sign * rig.sensor_volts_per_radian * (slope(sen.end) - slope(sen.start))
    assert tip_cf == pytest.approx(-7.44e-3, abs=0.01e-3)  # docs/modeling.md R
    assert np.mean(tip) == pytest.approx(tip_cf, rel=1e-2)
    assert np.mean(voc) == pytest.approx(voc_cf, rel=1e-2)
    model = AssumedModesModel(rig, n_modes=8)
    assert np.mean(tip) == pytest.approx(model.modes.tip() @ model.static_deflection(v_p), rel=1e-2)


# ---------------------------------------------------------------------------------------
# Dynamics
# ---------------------------------------------------------------------------------------
def test_rigid_limit_turns_like_one_rigid_body(paper_rig):
    # Reference: J omega' + B_m omega = k_u v_m with J = J_h + rho A L^3 / 3 (first-order
    # closed form). Tolerance 0.5 % of the final rate (the issue's). E is raised 1e4 times
    # (first clamped mode ~975 rad/s) so the flexible transient is below 0.2 % (measured).
    rig = paper_rig.replace(beam={"youngs_modulus": 1e4 * paper_rig.beam.youngs_modulus})
    stiff = FemPlant(rig)
    inertia = rig.hub.inertia + rig.beam.mass_per_length * rig.beam.length**3 / 3.0
    assert inertia == pytest.approx(rig.rigid_inertia)
    v_m, b_m, k_u = 10.0, rig.hub.friction, rig.hub.torque_constant
    rates, exact = [], []
    for _ in range(150):
        stiff.step([v_m, 0.0], 0.01)
        rates.append(stiff.signals["theta_rate"])
        exact.append(k_u * v_m / b_m * (1.0 - math.exp(-b_m * stiff.time / inertia)))
    rates, exact = np.array(rates), np.array(exact)
    assert np.max(np.abs(rates - exact)) < 5e-3 * exact[-1]


def _peaks(t: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Times and magnitudes of the extrema of |x|, refined by a parabola through 3 samples."""
    out = []
    a = np.abs(x)
    for i in range(1, len(x) - 1):
        if a[i] >= a[i - 1] and a[i] > a[i + 1]:
            y0, y1, y2 = a[i - 1], a[i], a[i + 1]
            d = 0.5 * (y0 - y2) / (y0 - 2 * y1 + y2)
            out.append((t[i] + d * (t[1] - t[0]), y1 - 0.25 * (y0 - y2) * d))
    return np.array(out)


def test_free_decay_gives_the_rigs_damping_ratio(clamped_plant, paper_rig):
    # Reference: the rig's zeta_1 (G7 calibration) measured by the logarithmic decrement of
    # the tip after a pluck, hub clamped. Tolerance 5 % relative (the issue's); measured
    # 0.05 %. Peaks before 1 s are skipped so that mode 2 (zeta_2 = 0.063) has died out.
    clamped_plant.reset(tip_force=0.05)
    dt = 0.002
    t, x = [], []
    for _ in range(2000):
        clamped_plant.step([0.0, 0.0], dt)
        t.append(clamped_plant.time)
        x.append(clamped_plant.signals["tip_deflection"])
    peaks = _peaks(np.array(t), np.array(x))
    peaks = peaks[peaks[:, 0] > 1.0]
    assert len(peaks) >= 8  # half periods, about 4 periods
    half_decrement = -np.polyfit(np.arange(len(peaks)), np.log(peaks[:, 1]), 1)[0]
    delta = 2.0 * half_decrement
    zeta = delta / math.sqrt(4 * math.pi**2 + delta**2)
    assert zeta == pytest.approx(paper_rig.damping_ratio, rel=0.05)
    # And the decaying oscillation is the first clamped mode.
    period = 2.0 * np.mean(np.diff(peaks[:, 0]))
    assert 2 * math.pi / period == pytest.approx(clamped_plant.omega_1, rel=2e-3)


def test_small_motor_step_matches_four_mode_reduced_model(plant, paper_rig):
    # Reference: the 4-mode reduced model (the paper's process model) with the FEM's
    # stiffness-proportional damping (G7), exact ZOH. A 1 V step keeps the motion small
    # (theta < 0.1 rad in 2 s), where the FEM's geometric nonlinearity is negligible.
    # Tolerances: hub angle 1 % (the issue's; measured 0.007 %); tip deflection RMS error
    # 0.5 % of the RMS tip deflection (measured 0.14 %, from modal truncation and the
    # integrator); sensor voltage the same bound (measured 0.14 %).
    reduced = LinearPlant(AssumedModesModel(paper_rig, n_modes=4, damping="stiffness"))
    plant.reset()
    rows = []
    for _ in range(200):
        plant.step([1.0, 0.0], 0.01)
        reduced.step([1.0, 0.0], 0.01)
        rows.append(
            [plant.signals[k] for k in ("theta", "tip_deflection", "v_oc")]
            + [reduced.signals[k] for k in ("theta", "tip_deflection", "v_oc")]
        )
    r = np.array(rows)

    def rms(a: np.ndarray) -> float:
        return float(np.sqrt(np.mean(a**2)))

    assert np.max(np.abs(r[:, 0] - r[:, 3])) < 1e-2 * np.max(np.abs(r[:, 3]))
    assert rms(r[:, 1] - r[:, 4]) < 5e-3 * rms(r[:, 4])
    assert rms(r[:, 2] - r[:, 5]) < 5e-3 * rms(r[:, 5])
    assert np.max(np.abs(r[:, 1])) > 1e-3  # the beam did deflect (3.9 mm)


def test_actuator_exerts_no_net_moment_on_the_hub(paper_rig):
    # Reference: conservation of angular momentum. With B_m = 0, no motor voltage and the
    # G3 moment pair as the only load, hub + beam must keep H = 0 while the hub does turn
    # in reaction to the beam's vibration. Tolerance 1e-4 of J_h max|theta'| (measured
    # 4e-6, the Newton tolerance); a single unpaired moment would give H ~ 7.6e-3 after 0.1
    # s, 2 orders of magnitude above the hub's own momentum scale.
    rig = paper_rig.replace(hub={"friction": 0.0})
    free = FemPlant(rig)
    momentum, rates = [], []
    for k in range(100):
        v_p = 200.0 if (k // 10) % 2 == 0 else -200.0
        free.step([0.0, v_p], 0.01)
        momentum.append(free.angular_momentum())
        rates.append(free.signals["theta_rate"])
    scale = rig.hub.inertia * np.max(np.abs(rates))
    assert scale > 1e-3  # the hub moved
    assert np.max(np.abs(momentum)) < 1e-4 * scale


def test_spinning_beam_frequency_shows_centrifugal_stiffening(paper_rig):
    # Reference: Southwell's rotating-beam result, first mode, zero hub radius, in the
    # plane of rotation: omega^2 = omega_0^2 + (K_1 - 1) Omega^2 with K_1 = 1.1933 (flapwise
    # coefficient of a uniform cantilever; in-plane the centrifugal softening -Omega^2
    # offsets part of it, docs/modeling.md N). Kinematic drive at Omega = 3 rad/s, pluck, damped
    # sinusoid fitted to the hub-frame tip deflection. The predicted shift is +0.91 %; the
    # tolerance 0.2 % is a fifth of it (measured -0.07 %), so a plant without the
    # stiffening fails. This exercises drive="prescribed" with a callable angle.
    omega_hub = 3.0
    spun = FemPlant(
        paper_rig,
        drive="prescribed",
        hub_angle=lambda t: omega_hub * t,
        hub_rate=lambda t: omega_hub,
    )
    spun.reset(tip_force=0.02)
    t, x, theta = [], [], []
    for _ in range(1500):
        spun.step([0.0, 0.0], 0.002)
        t.append(spun.time)
        x.append(spun.signals["tip_deflection"])
        theta.append(spun.signals["theta"])
    t, x = np.array(t), np.array(x)
    np.testing.assert_allclose(theta, omega_hub * t, rtol=1e-9)  # the drive is imposed
    keep = t > 0.5

    def decay(tt, a, s, w, ph, c):
        return a * np.exp(-s * tt) * np.cos(w * tt + ph) + c

    p0 = [x[0], 0.1, spun.omega_1, 0.0, 0.0]
    (_, _, omega, _, _), _ = curve_fit(decay, t[keep], x[keep], p0=p0)
    omega_0 = closed_form_clamped(paper_rig, 1)[0]
    southwell = math.sqrt(omega_0**2 + (1.1933 - 1.0) * omega_hub**2)
    assert southwell / omega_0 - 1.0 > 9e-3
    assert omega == pytest.approx(southwell, rel=2e-3)


# ---------------------------------------------------------------------------------------
# Interface
# ---------------------------------------------------------------------------------------
def test_implements_the_plant_protocol(plant, paper_rig):
    assert isinstance(plant, Plant)
    plant.reset()
    assert plant.time == 0.0 and plant.clip_count == 0 and plant.clipped is False
    assert set(SIGNAL_UNITS) <= set(plant.signals)
    assert all(v == 0.0 for k, v in plant.signals.items() if k != "tip_x")
    y = plant.step(np.array([5.0, 50.0]), 0.01)
    assert y.shape == (2,)
    assert y[0] == plant.signals["v_theta"] == paper_rig.hub.encoder_gain * plant.signals["theta"]
    assert y[1] == plant.signals["v_oc"]
    assert plant.signals["v_m"] == 5.0 and plant.signals["v_p"] == 50.0
    assert plant.time == pytest.approx(0.01)
    shape = plant.beam_shape()
    assert shape.shape == (plant.n_elements * 8 + 1, 2)
    np.testing.assert_allclose(shape[0], [0.0, 0.0], atol=1e-12)  # root on the hub axis
    np.testing.assert_allclose(shape[-1], plant.node_positions()[-1])
    # tip_deflection is the tip's coordinate normal to the hub frame's x axis.
    th = plant.signals["theta"]
    assert plant.signals["tip_deflection"] == pytest.approx(
        -math.sin(th) * shape[-1, 0] + math.cos(th) * shape[-1, 1]
    )


def test_stepping_reproduces_one_long_step(plant, paper_rig):
    # The step loop only advances Exudyn: ten 10 ms calls with a held input take the same
    # integrator steps as one 100 ms call. With the same steps and Newton settings in every
    # call they agree to the Newton tolerance (modified Newton may refresh its Jacobian at
    # a call boundary; measured 2.4e-8 relative). That holds for the step split (8 pieces
    # of 0.25 ms, then 2 ms steps in either chopping) with the Jacobian rule off (it is
    # decided per SolveSteps call, and the one long call starts at rest).
    same_steps = FemPlant(
        paper_rig, jump_split="step", jump_substeps=8, jump_scale=None, jacobian_update_angle=None
    )
    # The defaults: after the first-step split the steps grow back in stages that each
    # call divides into its own equal steps, and past 1.25 rad/s the chopped calls take a
    # Jacobian every step: two step sequences of one model, which differ by the
    # discretization error of those stages (measured 7.4e-6 relative; the accuracy
    # contract is 1.2e-3 of each signal's maximum).
    for p, rel in ((same_steps, 1e-6), (plant, 1e-4)):
        p.reset()
        for _ in range(10):
            p.step([20.0, 100.0], 0.01)
        stepped = dict(p.signals)
        p.reset()
        p.step([20.0, 100.0], 0.1)
        for key in ("theta", "theta_rate", "tip_deflection", "v_oc"):
            assert p.signals[key] == pytest.approx(stepped[key], rel=rel, abs=1e-12), key
        assert p.time == pytest.approx(0.1)
    assert plant.solver_statistics()["per_step_jacobian_steps"] == 0  # the long call


def test_inputs_beyond_the_amplifier_limits_are_clipped(plant, paper_rig):
    plant.reset()
    plant.step([100.0, -500.0], 0.01)  # G8: -50..50 V, -200..200 V
    assert plant.clipped is True and plant.clip_count == 1
    assert plant.signals["v_m"] == 50.0 and plant.signals["v_p"] == -200.0
    plant.step([10.0, 0.0], 0.01)
    assert plant.clipped is False and plant.clip_count == 1
    plant.reset()
    assert plant.clip_count == 0


def test_prescribed_drive_ignores_the_motor(clamped_plant):
    clamped_plant.reset()
    clamped_plant.step([50.0, 0.0], 0.01)
    assert clamped_plant.signals["theta"] == pytest.approx(0.0, abs=1e-12)
    assert clamped_plant.signals["v_m"] == 0.0
    assert clamped_plant.signals["tip_deflection"] == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"n_elements": 0}, "n_elements must be >= 1"),
        ({"n_elements": 3}, "n_elements must be >= 4"),
        ({"n_elements": 8.0}, "n_elements must be an integer"),
        ({"n_elements": True}, "n_elements must be an integer"),
        ({"step_size": 0.0}, "step_size must be positive"),
        ({"step_size": float("nan")}, "step_size must be positive"),
        ({"drive": "servo"}, "drive must be one of"),
        ({"hub_angle": 0.1}, "only used with drive='prescribed'"),
        ({"drive": "prescribed", "hub_angle": "fast"}, "hub_angle must be callable"),
        ({"newton_tolerance": -1.0}, "newton_tolerance must be positive"),
        ({"spectral_radius": 1.5}, "spectral_radius must be in"),
        ({"jump_substeps": 0}, r"jump_substeps must be an integer in \[1, 5000\]"),
        ({"jump_substeps": 5001}, r"jump_substeps must be an integer in \[1, 5000\]"),
    ],
)
def test_bad_construction_arguments_raise_value_error(paper_rig, kwargs, match):
    with pytest.raises(ValueError, match=match):
        FemPlant(paper_rig, **kwargs)


@pytest.mark.parametrize(
    ("u", "dt", "match"),
    [
        ([1.0, 0.0], 0.0, "dt must be positive"),
        ([1.0, 0.0], -0.01, "dt must be positive"),
        ([1.0, 0.0], float("inf"), "dt must be positive"),
        ([1.0, 0.0], float("nan"), "dt must be positive"),
        ([1.0, 0.0, 0.0], 0.01, r"shape \(2,\)"),
        ([[1.0, 0.0]], 0.01, r"shape \(2,\)"),
        ([float("nan"), 0.0], 0.01, "finite"),
        ([0.0, float("inf")], 0.01, "finite"),
    ],
)
def test_bad_step_arguments_raise_before_anything_runs(plant, u, dt, match):
    plant.reset()
    plant.step([1.0, 0.0], 0.01)
    before = (plant.time, dict(plant.signals), plant.clip_count)
    with pytest.raises(ValueError, match=match):
        plant.step(u, dt)
    assert (plant.time, plant.signals, plant.clip_count) == before


def test_newton_failure_raises_plant_error_and_keeps_the_last_good_state(paper_rig):
    # One Newton iteration against an unreachable tolerance cannot converge.
    failing = FemPlant(
        paper_rig,
        modified_newton=False,
        max_newton_iterations=1,
        newton_tolerance=1e-14,
        newton_absolute_tolerance=1e-14,
    )
    at_rest = dict(failing.signals)
    shape = failing.beam_shape()
    with pytest.raises(PlantError) as info:
        failing.step([40.0, 0.0], 0.01)
    err = info.value
    assert isinstance(err, RuntimeError)
    assert 0.0 < err.time <= 0.01 and err.last_good_time == 0.0
    assert "Newton did not converge" in err.reason and "t = " in str(err)
    assert failing.time == 0.0 and failing.signals == at_rest
    np.testing.assert_array_equal(failing.beam_shape(), shape)
    with pytest.raises(PlantError):  # refuses to continue from a failed state
        failing.step([0.0, 0.0], 0.01)
    failing.reset()
    assert failing.time == 0.0 and failing._failure is None


def test_prescribed_angle_without_rate_and_a_rotated_start(paper_rig):
    # The rate defaults to a central difference of the angle; a constant angle starts the
    # beam rotated and at rest (straight, no deflection).
    spin_up = FemPlant(paper_rig, drive="prescribed", hub_angle=lambda t: 0.5 * t**2)
    for _ in range(20):
        spin_up.step([0.0, 0.0], 0.01)
    assert spin_up.signals["theta"] == pytest.approx(0.5 * 0.2**2, rel=1e-9)
    assert spin_up.signals["theta_rate"] == pytest.approx(0.2, rel=1e-4)
    assert spin_up.signals["tip_deflection"] < 0.0  # the accelerated beam lags behind
    held = FemPlant(paper_rig, drive="prescribed", hub_angle=0.5)
    held.step([0.0, 0.0], 0.05)
    tip = held.node_positions()[-1]
    np.testing.assert_allclose(tip, [math.cos(0.5), math.sin(0.5)], atol=1e-9)
    assert held.signals["tip_deflection"] == pytest.approx(0.0, abs=1e-9)


def _motor_step_outputs(plant: FemPlant, duration: float) -> np.ndarray:
    plant.reset()
    rows = []
    for _ in range(round(duration / 0.01)):
        plant.step([40.0, 0.0], 0.01)
        rows.append([plant.signals[k] for k in ("theta", "tip_deflection", "v_oc")])
    return np.array(rows)


def _fine_reference(rig: RigSpec) -> FemPlant:
    """The accuracy reference of these tests: h = 2.5e-4 s, the jump split in 16, full
    Newton at 1e-8 (its own error is ~0.01 %, docs/fem_plant.md)."""
    return FemPlant(
        rig, step_size=2.5e-4, jump_substeps=16, modified_newton=False, newton_tolerance=1e-8
    )


def test_default_step_size_is_accurate_on_the_40_volt_step(paper_rig):
    # Reference: the same model at h = 2.5e-4 s with the jump split in 16 and full Newton
    # at 1e-8 (its own error is ~0.01 %, docs/fem_plant.md). 0.5 s of Fig. 4's 40 V step:
    # the default (h = 2 ms, split 8) must stay within 0.3 % of each signal's maximum
    # (measured ~0.1 % over 5 s); without the split it is 0.8 %, which this would catch.
    ref = _motor_step_outputs(_fine_reference(paper_rig), 0.5)
    out = _motor_step_outputs(FemPlant(paper_rig), 0.5)
    err = np.max(np.abs(out - ref), axis=0) / np.max(np.abs(ref), axis=0)
    assert np.all(err < 3e-3), err


@pytest.mark.slow
def test_default_step_size_is_accurate_over_five_seconds(paper_rig):
    # The benchmark's figure as a test: 5 s against h = 1.25e-4 s; 0.2 % (measured 0.12 %).
    ref = _motor_step_outputs(
        FemPlant(
            paper_rig,
            step_size=1.25e-4,
            jump_substeps=16,
            modified_newton=False,
            newton_tolerance=1e-8,
        ),
        5.0,
    )
    out = _motor_step_outputs(FemPlant(paper_rig), 5.0)
    err = np.max(np.abs(out - ref), axis=0) / np.max(np.abs(ref), axis=0)
    assert np.all(err < 2e-3), err


# ---------------------------------------------------------------------------------------
# Short steps (issue 12): advance exactly or refuse, never a wrong state
# ---------------------------------------------------------------------------------------
def test_a_step_below_min_step_is_refused_before_anything_runs(paper_rig):
    # The reproduction: a 1e-13 s step after an input change used to return
    # theta = -818 rad (Exudyn's index-3 generalized-alpha turns the round-off of the
    # constrained positions into accelerations ~ eps / h^2: 1e15 m/s^2 here). Now it is an
    # InputError naming dt and min_step, and the state is untouched.
    p = FemPlant(paper_rig)
    assert p.min_step == pytest.approx(2e-7)
    p.step([50.0, 200.0], 0.0033)
    before = (p.time, dict(p.signals))
    with pytest.raises(ValueError, match=r"dt must be at least min_step = 2e-07 s, got 1e-13"):
        p.step([1.0, 1.0], 1e-13)
    assert (p.time, p.signals) == before
    p.step([1.0, 1.0], 0.01)  # and the plant carries on, exactly as without the attempt
    q = FemPlant(paper_rig)
    q.step([50.0, 200.0], 0.0033)
    q.step([1.0, 1.0], 0.01)
    assert p.signals == q.signals
    assert abs(p.signals["theta"]) < 0.01 and abs(p.signals["tip_deflection"]) < 0.01
    fine = FemPlant(paper_rig, step_size=1e-5)
    assert fine.min_step == 1e-8  # MIN_STEP_FLOOR: the corruption sets in near 1e-9 s


@pytest.mark.parametrize(
    ("u_short", "u_after"),
    [([50.0, 200.0], [50.0, 200.0]), ([50.0, 200.0], [1.0, 1.0]), ([1.0, 1.0], [1.0, 1.0])],
    ids=["held-then-held", "held-then-jump", "jump-on-the-short-step"],
)
def test_a_step_of_min_step_keeps_the_trajectory_accurate(paper_rig, u_short, u_after):
    # A step of exactly min_step after 3.3 ms of 50 V / 200 V, then the rest of the 10 ms
    # sample with u_after, then 1 V / 1 V. Reference: the same calls converged (h = 5e-5 s,
    # jump split in 16, full Newton at 1e-8). Held input throughout the short step and the
    # sample: no worse than the run without the short step (measured 0.305 % of the v_oc
    # maximum against 0.310 %; the 1e-4 allows for the different grid). An input change on
    # the short step or right after it: within 3 % (measured 2.56 %, the documented cost
    # of an input change integrated from a step much shorter than a piece: the steps after
    # a short one grow by at most MAX_STEP_GROWTH, docs/fem_plant.md "Step-size changes";
    # 0.25 % without the short step).
    def run(short: float, **kw) -> np.ndarray:
        p = FemPlant(paper_rig, **kw)
        p.step([50.0, 200.0], 0.0033)
        if short:
            p.step(u_short, short)
        p.step(u_after, 0.01 - short)
        rows = []
        for _ in range(30):
            p.step([1.0, 1.0], 0.01)
            rows.append([p.signals[k] for k in ("theta", "tip_deflection", "v_oc")])
        return np.array(rows)

    converged = {"step_size": 5e-5, "jump_substeps": 16, "modified_newton": False}
    min_step = FemPlant(paper_rig).min_step
    ref = run(min_step, **converged, newton_tolerance=1e-8)
    short = run(min_step)
    scale = np.max(np.abs(ref), axis=0)
    err = np.max(np.abs(short - ref), axis=0) / scale
    assert np.all(np.isfinite(short))
    if u_short == u_after == [50.0, 200.0]:  # the input held through the short step
        base = run(0.0)
        ref_base = run(0.0, **converged, newton_tolerance=1e-8)
        err_base = np.max(np.abs(base - ref_base), axis=0) / scale
        assert np.all(err < err_base + 1e-4), (err, err_base)
    else:
        assert np.all(err < 3e-2), err


_LEGACY_SPLIT = {"jump_split": "step", "jump_substeps": 8, "jump_scale": None}


@pytest.mark.parametrize(
    ("split", "steps_10ms", "steps_1ms"),
    [
        # "step": 10 ms calls take 8 pieces and four 2 ms steps (12) a sample; 1 ms calls
        # take 4 pieces in each of the first two calls, then one 1 ms step a call (16).
        (_LEGACY_SPLIT, 3 * (8 + 4) + 5, 3 * (4 + 4 + 8) + 10),
        # "first" (the default): one 0.125 ms step, then steps of at most 8 times it (1 ms)
        # for the next twelve steps (MAX_STEP_GROWTH): 1 + 10 a sample in either chopping.
        ({}, 3 * (1 + 10) + 10, 3 * (2 + 9) + 10),
    ],
    ids=["step split", "first-step split"],
)
def test_the_post_jump_split_does_not_depend_on_how_the_caller_chops_time(
    paper_rig, split, steps_10ms, steps_1ms
):
    # After an input change the split integration is carried across calls (before, each
    # call split its own first step only). Reference: h = 1.25e-4 s, jump split in 16,
    # full Newton at 1e-8. Inputs jumping hard at every sample: both runs stay within 1 %
    # of each signal's maximum (measured 0.67 % and 0.71 % with the step split, the
    # documented accuracy for random jumps at the limits, docs/fem_plant.md).
    ref = FemPlant(
        paper_rig, step_size=1.25e-4, jump_substeps=16, modified_newton=False, newton_tolerance=1e-8
    )
    a, b = FemPlant(paper_rig, **split), FemPlant(paper_rig, **split)
    keys = ("theta", "tip_deflection", "v_oc")
    rows = {"ref": [], "a": [], "b": []}
    for u in ([40.0, 200.0], [-20.0, -150.0], [10.0, 0.0], [10.0, 0.0]):
        ref.step(u, 0.01)
        a.step(u, 0.01)
        for _ in range(10):
            b.step(u, 0.001)
        for name, p in (("ref", ref), ("a", a), ("b", b)):
            rows[name].append([p.signals[k] for k in keys])
    r = np.array(rows["ref"])
    for name in ("a", "b"):
        err = np.max(np.abs(np.array(rows[name]) - r), axis=0) / np.max(np.abs(r), axis=0)
        assert np.all(err < 1e-2), (name, err)
    assert a.solver_statistics()["steps"] == steps_10ms
    assert b.solver_statistics()["steps"] == steps_1ms


# ---------------------------------------------------------------------------------------
# Step-size changes: generalized-alpha's stiff modes under a sample pattern of pieces
# ---------------------------------------------------------------------------------------
def _delayed_ramp(plant: FemPlant, delay: float, n: int) -> np.ndarray:
    """A PI-like input (v_m falling 0.14 V a sample from 30 V) through a computational
    delay: each 10 ms sample is the previous input for ``delay`` s, then the new one (the
    harness's pieces, docs/modeling.md I1). Rows of [theta, tip_deflection, v_oc] a sample."""
    rows, u_prev = [], np.zeros(2)
    for k in range(n):
        u = np.array([30.0 - 0.14 * k, 0.0])
        plant.step(u_prev, delay)
        plant.step(u, 0.01 - delay)
        rows.append([plant.signals[key] for key in ("theta", "tip_deflection", "v_oc")])
        u_prev = u
    return np.array(rows)


def test_an_8_03_ms_delay_pattern_integrates_like_a_fine_reference(paper_rig):
    # The imperfections study's failure, as a direct sequence of step calls: pieces of
    # 8.03 ms and 1.97 ms with the input changing every sample. The post-jump zone left a
    # 3e-5 s step before the 2 ms steps of every sample, an up-jump of 67 that makes
    # generalized-alpha's unresolved axial modes grow by 1.37 a sample (docs/fem_plant.md,
    # "Step-size changes"): Newton failed at t = 0.498 s ("reduction of step size reached
    # minimum step size"), after v_oc had drifted 8.6 % off. Reference: h = 2.5e-4 s, jump
    # split in 16, full Newton at 1e-8, the same pieces. 0.55 s: within 0.3 % of each
    # signal's maximum (measured 0.11 %, 0.11 % and 0.12 %, as for the 8 ms delay, whose
    # pattern was always stable).
    out = _delayed_ramp(FemPlant(paper_rig), 0.00803, 55)
    ref = _delayed_ramp(_fine_reference(paper_rig), 0.00803, 55)
    err = np.max(np.abs(out - ref), axis=0) / np.max(np.abs(ref), axis=0)
    assert np.all(err < 3e-3), err


def test_integrator_steps_tile_each_call_and_grow_at_most_eightfold(paper_rig, monkeypatch):
    # The stepping rule that keeps generalized-alpha stable under changing step sizes,
    # checked on the plan alone (Exudyn's advance replaced by a recorder): over seeded
    # random calls (dt log-uniform from min_step to 20 ms, input changing or held), each
    # call's steps tile [t, t + dt] exactly, none is shorter than min_step or longer than
    # step_size, and none is longer than MAX_STEP_GROWTH times the shortest of the
    # STEP_GROWTH_WINDOW steps before it. Without the rule a 2e-7 s call was followed by
    # a 0.25 ms step (1250 times longer); without the zone rounding a 3e-5 s zone remainder
    # by a 2 ms step.
    from fem_plant.plant import MAX_STEP_GROWTH, STEP_GROWTH_WINDOW

    p = FemPlant(paper_rig)
    calls: list[list[tuple[float, float, int]]] = []
    monkeypatch.setattr(p, "_advance", lambda t0, t1, n: calls[-1].append((t0, t1, n)))
    rng = np.random.default_rng(7)
    steps: list[float] = []
    u = np.zeros(2)
    for _ in range(400):
        dt = float(np.exp(rng.uniform(np.log(p.min_step), np.log(0.02))))
        if rng.random() < 0.5:
            u = rng.uniform(-20.0, 20.0, 2)
        t = p.time
        calls.append([])
        p.step(u, dt)
        groups = calls[-1]
        assert groups[0][0] == t and groups[-1][1] == t + dt
        for (_, end, _), (start, _, _) in itertools.pairwise(groups):
            assert start == end
        for t0, t1, n in groups:
            steps += [(t1 - t0) / n] * n
    h = np.array(steps)
    assert h.min() >= p.min_step * (1 - 1e-9) and h.max() <= p.step_size * (1 + 1e-9)
    window_min = np.array([h[max(0, i - STEP_GROWTH_WINDOW) : i].min() for i in range(1, len(h))])
    assert np.all(h[1:] <= MAX_STEP_GROWTH * window_min * (1 + 1e-9))
    assert np.max(h[1:] / window_min) > 7.9  # the bound is reached, not just respected


# ---------------------------------------------------------------------------------------
# Newton tolerances that scale with the rig (issue 12)
# ---------------------------------------------------------------------------------------
def test_default_absolute_tolerance_scales_with_the_rig(paper_rig):
    # The old fixed 1e-7 sat below the residual's round-off floor of a 64-element mesh
    # (~3e-7, fem_plant.tolerances): a 1 V actuator step could never converge. The default
    # now follows the floor of the rig and mesh, and the same run converges.
    from fem_plant.tolerances import newton_absolute_tolerance

    fine = FemPlant(paper_rig, n_elements=64)
    assert fine.newton_absolute_tolerance == newton_absolute_tolerance(paper_rig, fine.node_x)
    assert FemPlant(paper_rig).newton_absolute_tolerance == pytest.approx(3.2e-7, rel=0.01)
    fine.step([0.0, 1.0], 0.01)
    assert fine.signals["v_oc"] != 0.0
    old = FemPlant(paper_rig, n_elements=64, newton_absolute_tolerance=1e-7)
    with pytest.raises(PlantError, match="Newton"):
        old.step([0.0, 1.0], 0.01)


def _long_rig(paper_rig):
    """The issue's 8 m aluminium beam: A = 7.3e-5 m^2, I = 8.2e-9 m^4 (2 mm x 36.7 mm)."""
    thickness = math.sqrt(12 * 8.2e-9 / 7.3e-5)
    width = 7.3e-5 / thickness
    return paper_rig.replace(
        beam={"length": 8.0, "width": width, "thickness": thickness},
        sensor={"width": width},
        actuator={"width": width},
    )


def test_long_beam_runs_with_the_defaults_at_the_documented_accuracy(paper_rig):
    # The 8 m beam with 32 elements and default settings: clamped frequencies 1..4 within
    # 0.1 % of (15) (measured <= 0.0012 %), and 0.3 s of both inputs at their limits runs
    # (the old fixed tolerance sat at this mesh's round-off floor, 1.1e-7).
    rig = _long_rig(paper_rig)
    assert rig.beam.area == pytest.approx(7.3e-5) and rig.beam.second_moment == pytest.approx(
        8.2e-9
    )
    plant = FemPlant(rig, n_elements=32)
    np.testing.assert_allclose(
        plant.natural_frequencies("clamped", 4), closed_form_clamped(rig), rtol=1e-3
    )
    for k in range(30):
        plant.step([50.0, 200.0 if k < 15 else -200.0], 0.01)
    assert plant.signals["tip_deflection"] < 0.0 and plant.signals["theta"] > 0.0


@pytest.mark.slow
def test_long_beam_32_elements_against_a_finer_mesh(paper_rig):
    # Reference: the same rig with 128 elements (mesh error ~1e-6 % there), same default
    # time integration, so only the mesh differs. Three inputs (40 V step 3 s, +/-200 V
    # square wave 1 s, random ZOH 1 s): max error / max |reference| below 0.01 % for theta,
    # tip deflection and v_oc (measured <= 0.0005 %). The time-step error at the default
    # step is the larger part (0.1 to 1.2 %, docs/fem_plant.md).
    rig = _long_rig(paper_rig)
    rng = np.random.default_rng(0)
    cases = [
        np.tile([40.0, 0.0], (300, 1)),
        np.array([[0.0, 200.0 if (k // 25) % 2 == 0 else -200.0] for k in range(100)]),
        np.column_stack([rng.uniform(-50, 50, 100), rng.uniform(-200, 200, 100)]),
    ]
    for inputs in cases:
        out = []
        for n in (32, 128):
            plant = FemPlant(rig, n_elements=n)
            rows = []
            for u in inputs:
                plant.step(u, 0.01)
                rows.append([plant.signals[k] for k in ("theta", "tip_deflection", "v_oc")])
            out.append(np.array(rows))
        err = np.max(np.abs(out[0] - out[1]), axis=0) / np.max(np.abs(out[1]), axis=0)
        assert np.all(err < 1e-4), err


# ---------------------------------------------------------------------------------------
# Linearization (the reference of the reduced model's statics and frequency response)
# ---------------------------------------------------------------------------------------
def test_linearized_plant_has_the_plants_frequencies_and_damping(plant, paper_rig):
    # Same mesh, same damping: the undamped eigenvalues of the linearization are those of
    # natural_frequencies (Exudyn's own eigen solver) to 1e-6, and its first clamped mode
    # has the calibrated zeta_1 = 0.01 (G7).
    for hub in ("free", "clamped"):
        lin = plant.linearized(hub, ("v_oc",))
        omega = np.sort(np.sqrt(np.abs(np.linalg.eigvals(np.linalg.solve(lin.M, lin.K)))))
        if hub == "free":
            omega = omega[1:]
        np.testing.assert_allclose(omega[:4], plant.natural_frequencies(hub, 4), rtol=1e-6)
    lin = plant.linearized("clamped", ("tip_deflection",))
    n = lin.M.shape[0]
    a = np.block(
        [
            [np.zeros((n, n)), np.eye(n)],
            [-np.linalg.solve(lin.M, lin.K), -np.linalg.solve(lin.M, lin.D)],
        ]
    )
    lam = np.linalg.eigvals(a)
    lam = lam[lam.imag > 0]
    first = lam[np.argmin(np.abs(lam))]
    assert -first.real / abs(first) == pytest.approx(paper_rig.damping_ratio, rel=1e-3)
    with pytest.raises(ValueError, match="hub: a static gain needs the clamped hub"):
        plant.linearized("free").static_gain()
    with pytest.raises(ValueError, match="outputs: unknown output 'tip'"):
        plant.linearized("free", ("tip",))
