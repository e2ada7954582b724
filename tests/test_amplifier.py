"""Amplifier dynamics (docs/modeling.md I3) in both plants, against closed forms.

The model: the command is clipped to the rails, then ``da/dt = clip((c - a)/tau, -S, S)``
per channel. References: the first-order step response (63.2 % at t = tau), the ramp at
the slew rate, an independent ODE solver, and for the plants the closed-form response of a
rigid hub to a lagged or ramped torque, and the FEM's own linearization stepped exactly.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from fem_plant import (
    TYPICAL_AMPLIFIER_DYNAMICS,
    AmplifiedLinearStep,
    AmplifierDynamics,
    RigSpec,
    RigSpecError,
)
from reduced_model import AssumedModesModel, LinearPlant


def _rig(paper_rig: RigSpec, **amplifier: float) -> RigSpec:
    return paper_rig.replace(amplifier=amplifier)


def _ode_reference(rig: RigSpec, a0: np.ndarray, c: np.ndarray, t: float) -> np.ndarray:
    """The amplifier ODE integrated by LSODA (independent of the closed form); lag > 0."""
    tau, s = rig.amplifier.time_constants, rig.amplifier.slew_rates

    def rhs(_t: float, a: np.ndarray) -> np.ndarray:
        return np.clip((c - a) / tau, -s, s)

    sol = solve_ivp(rhs, (0.0, t), a0, method="LSODA", rtol=1e-11, atol=1e-12)
    return sol.y[:, -1]


# ---------------------------------------------------------------------------------------
# The closed form (no Exudyn)
# ---------------------------------------------------------------------------------------
def test_lag_alone_reaches_63_percent_at_one_time_constant(paper_rig):
    # Reference: a first-order lag's step response c (1 - exp(-t / tau)); exact to round-off.
    rig = _rig(paper_rig, motor_time_constant=2e-3, piezo_time_constant=5e-4)
    dyn = AmplifierDynamics(rig.amplifier)
    c = np.array([40.0, -150.0])
    for t in (5e-4, 2e-3, 7e-3):
        expected = c * (1.0 - np.exp(-t / rig.amplifier.time_constants))
        np.testing.assert_allclose(dyn.output(np.zeros(2), c, t), expected, rtol=1e-14)
    assert dyn.output(np.zeros(2), c, 2e-3)[0] == pytest.approx(40.0 * (1 - math.exp(-1)))


def test_slew_limit_alone_is_a_ramp_at_the_slew_rate(paper_rig):
    # Reference: a pure rate limiter ramps at S until it reaches the command, then holds it.
    rig = _rig(paper_rig, motor_slew_rate=1e3, piezo_slew_rate=4e4)
    dyn = AmplifierDynamics(rig.amplifier)
    a0, c = np.array([-10.0, 200.0]), np.array([30.0, -200.0])
    np.testing.assert_allclose(dyn.switch_times(a0, c), [0.04, 0.01], rtol=1e-14)
    np.testing.assert_allclose(dyn.output(a0, c, 5e-3), [-5.0, 0.0], rtol=1e-14)
    np.testing.assert_allclose(dyn.output(a0, c, 0.05), c, rtol=1e-14)


def test_lag_with_slew_limit_matches_an_ode_solver(paper_rig):
    # Reference: LSODA on da/dt = clip((c - a)/tau, -S, S) at rtol 1e-11: slew phase, then
    # lag, switching where |c - a| = S tau. Tolerance 1e-8 V (the solver's accuracy).
    rig = _rig(
        paper_rig,
        motor_time_constant=1e-3,
        motor_slew_rate=1e4,
        piezo_time_constant=2e-4,
        piezo_slew_rate=2e5,
    )
    dyn = AmplifierDynamics(rig.amplifier)
    a0, c = np.array([5.0, -120.0]), np.array([-45.0, 190.0])
    t_s = dyn.switch_times(a0, c)
    np.testing.assert_allclose(t_s, [(50.0 - 10.0) / 1e4, (310.0 - 40.0) / 2e5], rtol=1e-14)
    for t in (1e-3, 1.5e-3, 3e-3, 4e-3, 1e-2):
        np.testing.assert_allclose(dyn.output(a0, c, t), _ode_reference(rig, a0, c, t), atol=1e-8)
    # The response object of the FEM plant evaluates the same closed form.
    response = dyn.response(a0, c)
    for t in (1e-4, 2e-3, 9e-3):
        np.testing.assert_allclose(response(t), dyn.output(a0, c, t), rtol=1e-15, atol=1e-12)


def test_ideal_amplifier_is_recognised_and_applies_the_command(paper_rig):
    dyn = AmplifierDynamics(paper_rig.amplifier)
    assert dyn.is_ideal and not paper_rig.amplifier.has_dynamics
    c = np.array([12.0, -7.0])
    np.testing.assert_array_equal(dyn.output(np.zeros(2), c, 0.0), c)
    partial = AmplifierDynamics(_rig(paper_rig, piezo_time_constant=1e-3).amplifier)
    assert not partial.is_ideal and list(partial.ideal) == [True, False]


def test_output_stays_within_the_rails_for_any_command(paper_rig):
    # Clip first, then the lag: the output moves monotonically towards a command inside
    # the rails, so it can never leave them (checked on random commands and states).
    rig = _rig(paper_rig, motor_time_constant=3e-3, motor_slew_rate=2e3, piezo_slew_rate=1e4)
    dyn = AmplifierDynamics(rig.amplifier)
    rng = np.random.default_rng(3)
    a = np.zeros(2)
    for _ in range(200):
        c, _ = rig.amplifier.clip(rng.uniform(-500.0, 500.0, 2))
        for t in np.linspace(0.0, 0.01, 7):
            out = dyn.output(a, c, t)
            assert np.all(out >= rig.amplifier.lower) and np.all(out <= rig.amplifier.upper)
        a = dyn.output(a, c, 0.01)


# ---------------------------------------------------------------------------------------
# Rig fields
# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("field", "value", "match"),
    [
        ("motor_time_constant", -1e-3, "amplifier.motor_time_constant: must be non-negative"),
        ("piezo_time_constant", math.inf, "amplifier.piezo_time_constant: must be finite"),
        ("motor_slew_rate", 0.0, r"amplifier.motor_slew_rate: must be positive \(inf"),
        ("piezo_slew_rate", math.nan, "amplifier.piezo_slew_rate: must be positive"),
        ("piezo_slew_rate", "fast", "amplifier.piezo_slew_rate: must be a real number"),
    ],
)
def test_bad_amplifier_dynamics_name_the_field(paper_rig, field, value, match):
    with pytest.raises(RigSpecError, match=match):
        paper_rig.replace(amplifier={field: value})


def test_amplifier_dynamics_round_trip_through_toml(tmp_path, paper_rig):
    # inf (no slew limit) is a TOML float: the round trip is exact either way.
    rig = paper_rig.replace(amplifier={**TYPICAL_AMPLIFIER_DYNAMICS, "piezo_slew_rate": math.inf})
    path = tmp_path / "rig.toml"
    rig.to_toml(path)
    assert "piezo_slew_rate = inf" in path.read_text()
    assert RigSpec.from_toml(path) == rig
    assert RigSpec.from_toml(path).amplifier.motor_slew_rate == 1e4


# ---------------------------------------------------------------------------------------
# LinearPlant: exact
# ---------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def amplified_rig(paper_rig) -> RigSpec:
    return _rig(
        paper_rig,
        motor_time_constant=2e-3,
        motor_slew_rate=5e3,
        piezo_time_constant=1e-3,
        piezo_slew_rate=1e5,
    )


def _random_commands(n: int, seed: int = 1) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.column_stack([rng.uniform(-60, 60, n), rng.uniform(-250, 250, n)])


def test_linear_plant_step_is_exact_for_any_step_length(amplified_rig):
    # Exactness means splitting a step changes nothing: one 10 ms step, ten 1 ms steps and
    # 7 + 3 ms give the same state to round-off (1e-12 of the state).
    model = AssumedModesModel(amplified_rig, n_modes=4)
    plants = [LinearPlant(model) for _ in range(3)]
    for u in _random_commands(30):
        plants[0].step(u, 0.01)
        for _ in range(10):
            plants[1].step(u, 0.001)
        plants[2].step(u, 0.007)
        plants[2].step(u, 0.003)
    scale = np.max(np.abs(plants[0].x))
    for other in plants[1:]:
        np.testing.assert_allclose(other.x, plants[0].x, atol=1e-12 * scale)
        np.testing.assert_allclose(other.u, plants[0].u, atol=1e-9)


def test_linear_plant_matches_an_ode_solver_with_the_amplifier_state(amplified_rig):
    # Reference: LSODA on the augmented system x' = A x + B a, a' = clip((c - a)/tau, -S, S)
    # (rtol 1e-11): the plant's state and its amplifier output agree to 1e-8 relative.
    model = AssumedModesModel(amplified_rig, n_modes=4)
    plant = LinearPlant(model)
    a_mat, b_mat, _, _ = model.state_space()
    amp = amplified_rig.amplifier
    z = np.zeros(model.n_states + 2)
    for u in _random_commands(20, seed=2):
        c, _ = amp.clip(u)

        def rhs(_t: float, z: np.ndarray, c: np.ndarray = c) -> np.ndarray:
            a = z[-2:]
            da = np.clip((c - a) / amp.time_constants, -amp.slew_rates, amp.slew_rates)
            return np.concatenate([a_mat @ z[:-2] + b_mat @ a, da])

        z = solve_ivp(rhs, (0.0, 0.01), z, method="LSODA", rtol=1e-11, atol=1e-13).y[:, -1]
        plant.step(u, 0.01)
    np.testing.assert_allclose(plant.x, z[:-2], atol=1e-8 * np.max(np.abs(z[:-2])))
    np.testing.assert_allclose(plant.u, z[-2:], atol=1e-7)
    assert plant.signals["v_m"] == plant.u[0] and plant.signals["v_p"] == plant.u[1]


def test_linear_plant_reports_the_amplifier_output_and_the_command(amplified_rig):
    plant = LinearPlant(AssumedModesModel(amplified_rig, n_modes=2))
    plant.step([80.0, 300.0], 1e-3)  # clipped to 50 V, 200 V; then the slew phase
    np.testing.assert_array_equal(plant.command, [50.0, 200.0])
    assert plant.clipped
    # 1 ms of slew at 5e3 V/s (motor) and 1e5 V/s (piezo), both still ramping.
    np.testing.assert_allclose([plant.signals["v_m"], plant.signals["v_p"]], [5.0, 100.0])
    plant.reset()
    np.testing.assert_array_equal(plant.u, [0.0, 0.0])


def test_ideal_amplifier_keeps_the_zoh_step(paper_rig):
    # The default (ideal) amplifier takes the plant's original ZOH path: the same numbers
    # as before this feature, so the paper job does not change.
    model = AssumedModesModel(paper_rig, n_modes=4)
    plant = LinearPlant(model)
    assert plant._amplified is None
    from reduced_model.discrete import zoh_matrices

    a_mat, b_mat, _, _ = model.state_space()
    ad, bd = zoh_matrices(a_mat, b_mat, 0.01)
    x = np.zeros(model.n_states)
    for u in _random_commands(5):
        c, _ = paper_rig.amplifier.clip(u)
        x = ad @ x + bd @ c
        plant.step(u, 0.01)
    np.testing.assert_array_equal(plant.x, x)


def test_statically_corrected_plant_feeds_the_amplifier_output_through(amplified_rig):
    # With the static correction the outputs are C x + D a: D multiplies what the amplifier
    # applies at the end of the step, not the command.
    model = AssumedModesModel(amplified_rig, n_modes=2, static_correction=True)
    plant = LinearPlant(model)
    y = plant.step([0.0, 200.0], 1e-3)  # piezo still ramping: a = 100 V
    rows, feed = model.output_maps(("v_theta", "v_oc"))
    np.testing.assert_allclose(y, rows @ plant.x + feed @ plant.u, rtol=1e-14)
    assert plant.u[1] == pytest.approx(100.0)


def test_exact_stepper_refuses_bad_matrices(amplified_rig):
    dyn = AmplifierDynamics(amplified_rig.amplifier)
    with pytest.raises(ValueError, match="b must have shape"):
        AmplifiedLinearStep(np.eye(3), np.zeros((3, 1)), dyn)
    with pytest.raises(TypeError, match="dynamics must be an AmplifierDynamics"):
        AmplifiedLinearStep(np.eye(3), np.zeros((3, 2)), amplified_rig.amplifier)


# ---------------------------------------------------------------------------------------
# FEM truth
# ---------------------------------------------------------------------------------------
def _ramp_response(t: np.ndarray, t_m: float) -> np.ndarray:
    """Response of J w' + B w = B u to u = t (unit ramp), per unit gain: t - T (1 - e^-t/T)."""
    t = np.maximum(t, 0.0)
    return t - t_m * (1.0 - np.exp(-t / t_m))


@pytest.mark.parametrize(
    ("amplifier", "kind"),
    [({"motor_time_constant": 0.02}, "lag"), ({"motor_slew_rate": 100.0}, "ramp")],
)
def test_fem_rigid_hub_follows_the_amplifier_closed_form(paper_rig, amplifier, kind):
    # Reference: J w' + B_m w = k_u a(t) with J the rigid inertia, a(t) the lagged step
    # (tau = 20 ms) or the 100 V/s ramp to 10 V: second-order closed forms. E x 1e4 makes
    # the arm rigid (as the rigid-limit test of test_fem_plant.py); tolerance 0.5 % of the
    # final rate, that test's.
    pytest.importorskip("exudyn")
    from fem_plant.plant import FemPlant

    rig = paper_rig.replace(
        beam={"youngs_modulus": 1e4 * paper_rig.beam.youngs_modulus}, amplifier=amplifier
    )
    plant = FemPlant(rig)
    v_m, b_m, k_u = 10.0, rig.hub.friction, rig.hub.torque_constant
    t_m = rig.rigid_inertia / b_m
    times, rates, volts = [], [], []
    for _ in range(150):
        plant.step([v_m, 0.0], 0.01)
        times.append(plant.time)
        rates.append(plant.signals["theta_rate"])
        volts.append(plant.signals["v_m"])
    t = np.array(times)
    gain = k_u * v_m / b_m
    if kind == "lag":
        tau = amplifier["motor_time_constant"]
        exact = gain * (1 - (t_m * np.exp(-t / t_m) - tau * np.exp(-t / tau)) / (t_m - tau))
        np.testing.assert_allclose(volts, v_m * (1 - np.exp(-t / tau)), rtol=1e-12)
    else:
        slope = amplifier["motor_slew_rate"]
        t_r = v_m / slope
        exact = k_u * slope / b_m * (_ramp_response(t, t_m) - _ramp_response(t - t_r, t_m))
        np.testing.assert_allclose(volts, np.minimum(slope * t, v_m), rtol=1e-12)
    assert np.max(np.abs(np.array(rates) - exact)) < 5e-3 * gain


def _linearized_state_space(lin) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    n = lin.M.shape[0]
    m_inv = np.linalg.inv(lin.M)
    a = np.block([[np.zeros((n, n)), np.eye(n)], [-m_inv @ lin.K, -m_inv @ lin.D]])
    b = np.vstack([np.zeros((n, 2)), m_inv @ lin.B])
    c = np.hstack([lin.C, np.zeros((lin.C.shape[0], n))])
    return a, b, c


def _errors_against_linearization(plant, rig, *, check_output: bool = False) -> np.ndarray:
    """Max |FEM - linearization| / max |linearization| of [tip deflection, v_oc] over 30
    random piezo commands (+-200 V, seed 0) at 10 ms: the FEM's clamped linearization
    stepped exactly with the rig's amplifier (AmplifiedLinearStep). ``check_output``: the
    FEM's reported v_p is the exact amplifier output at every sample (1e-12)."""
    outputs = ("tip_deflection", "v_oc")
    a, b, c = _linearized_state_space(plant.linearized("clamped", outputs))
    stepper = AmplifiedLinearStep(a, b, AmplifierDynamics(rig.amplifier))
    rng = np.random.default_rng(0)
    x, amp = np.zeros(a.shape[0]), np.zeros(2)
    fem, lin = [], []
    for v_p in rng.uniform(-200.0, 200.0, 30):
        x, amp = stepper.step(x, amp, np.array([0.0, v_p]), 0.01)
        plant.step([0.0, v_p], 0.01)
        lin.append(c @ x)
        fem.append([plant.signals[k] for k in outputs])
        if check_output:
            assert plant.signals["v_p"] == pytest.approx(amp[1], rel=1e-12, abs=1e-9)
    fem, lin = np.array(fem), np.array(lin)
    return np.max(np.abs(fem - lin), axis=0) / np.max(np.abs(lin), axis=0)


def test_fem_matches_its_linearization_stepped_exactly_with_the_amplifier(paper_rig):
    # Reference: the FEM's own linearization (clamped hub, M D K B C) driven by the exact
    # amplifier output (AmplifiedLinearStep): isolates how the FEM applies a(t) (symbolic
    # load user functions, a(t_{n+1}) per integrator step) plus its time-step error. Random
    # piezo commands at every 10 ms sample, up to the rails, with a 1 ms lag and a 2e4 V/s
    # slew limit. Tolerance 2.5 % of the signals' maxima: the documented generalized-alpha
    # error at h = 2 ms for inputs that jump at every sample is up to 1.8 % (docs/
    # fem_plant.md); measured 1.0 % (tip) and 0.6 % (v_oc), below the ideal amplifier's
    # 1.8 % and 1.1 % on the same commands (a lag smooths the loads). 8 elements: the same
    # errors as 16 (measured), and the exact steps of the 16-element linearization (an
    # expm of a 134-square matrix with a 1-norm of 1e14 per split) take 10 s; the slow
    # variant runs 16 elements at a finer step.
    pytest.importorskip("exudyn")
    from fem_plant.plant import FemPlant

    rig = _rig(paper_rig, piezo_time_constant=2e-3, piezo_slew_rate=2e4)
    plant = FemPlant(rig, drive="prescribed", n_elements=8)
    errors = _errors_against_linearization(plant, rig, check_output=True)
    assert np.all(errors < 0.025), errors


def test_fem_resolves_a_slew_ramp_shorter_than_its_step(paper_rig):
    # The typical piezo driver (TYPICAL_AMPLIFIER_DYNAMICS: 1e-5 s, 5e5 V/s): a +-200 V
    # command ramps for up to 0.8 ms, less than one 2 ms integrator step. Reference: the
    # FEM's own linearization stepped exactly (as above). Without the step boundary at the
    # ramp's end (fem_plant.plant.RAMP_STEPS) the error was 1.64 % (tip) and 1.13 % (v_oc),
    # the ramp applied as if it lasted 1.1 ms; with it 0.44 % and 0.30 % (measured).
    # Tolerance 0.6 %: above the measured 0.44 %, below the 1.13 % of the old handling.
    pytest.importorskip("exudyn")
    from fem_plant.plant import FemPlant

    rig = _rig(paper_rig, piezo_time_constant=1e-5, piezo_slew_rate=5e5)
    plant = FemPlant(rig, drive="prescribed", n_elements=8)
    errors = _errors_against_linearization(plant, rig)
    assert np.all(errors < 6e-3), errors


def test_linear_plant_lag_reaches_63_percent_after_one_time_constant(paper_rig):
    # Reference: the first-order step response, at the plant level: after one step of
    # length tau the reported v_m is c (1 - 1/e) (exact to round-off).
    rig = _rig(paper_rig, motor_time_constant=4e-3)
    plant = LinearPlant(AssumedModesModel(rig, n_modes=1))
    plant.step([30.0, 0.0], 4e-3)
    assert plant.signals["v_m"] == pytest.approx(30.0 * (1.0 - math.exp(-1.0)), rel=1e-13)
    plant.step([30.0, 0.0], 4e-3)
    assert plant.signals["v_m"] == pytest.approx(30.0 * (1.0 - math.exp(-2.0)), rel=1e-13)


@pytest.mark.slow
def test_fem_amplifier_error_falls_with_the_step(paper_rig):
    # Slow variant of the linearization check: the default 16 elements at h = 0.5 ms, the
    # same random piezo commands (lag 2 ms, 2e4 V/s) leave 0.07 % and 0.05 % (measured);
    # tolerance 0.3 %.
    pytest.importorskip("exudyn")
    from fem_plant.plant import FemPlant

    rig = _rig(paper_rig, piezo_time_constant=2e-3, piezo_slew_rate=2e4)
    plant = FemPlant(rig, drive="prescribed", step_size=5e-4)
    errors = _errors_against_linearization(plant, rig)
    assert np.all(errors < 3e-3), errors
