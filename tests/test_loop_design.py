"""The loop-aware MPC design (issue 21 item 2: studies/loop_design.py,
reduced_model/loop_states.py).

Each rule against an independent reference: the delay states against the closed-form
response of a delayed ZOH step, the lag and high-pass states against their closed-form
step responses, the noise inflation against its arithmetic; the ideal loop's design
against today's bit for bit; the augmented law against ``LinearMPC.step``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from fem_plant.errors import InputError
from fem_plant.rig import RigSpec
from mpc import KalmanEstimator, LinearMPC, MPCError
from mpc.analysis import linear_controller
from reduced_model import AssumedModesModel
from reduced_model.loop_states import (
    LoopStateSpace,
    add_input_lags,
    add_output_high_pass,
    discretize_delayed,
    zoh_delay_matrices,
)
from studies.controllers import make_mpc
from studies.loop import LoopOptions, Quantizer
from studies.loop_design import LoopDesign, loop_design_settings

TS = 0.01


def _response(model, u: np.ndarray, x0: np.ndarray | None = None) -> np.ndarray:
    """Outputs y_0..y_{N-1} of a discrete model (D = 0) for inputs u (N, nu)."""
    x = np.zeros(model.A.shape[0]) if x0 is None else np.array(x0, dtype=float)
    out = []
    for uk in u:
        out.append(model.C @ x)
        x = model.A @ x + model.B @ uk
    return np.array(out)


# ------------------------------------------------------------------ the state blocks
@pytest.mark.parametrize("fraction", [0.0, 0.3, 0.77, 1.0])
def test_delay_states_reproduce_a_delayed_zoh_step(fraction: float) -> None:
    # x' = -a x + b u(t - tau_d), u a unit step at t = 0 (u_{-1} = 0): closed form
    # x(t) = b / a (1 - e^{-a (t - tau_d)}) for t >= tau_d, 0 before. Tolerance 1e-13:
    # round-off of the matrix exponentials (values of order 1).
    a, b = 3.0, 2.0
    tau = fraction * TS
    ss = LoopStateSpace(np.array([[-a]]), np.array([[b]]), np.eye(1), np.zeros((1, 1)))
    model, c_meas = discretize_delayed(ss, TS, tau)
    assert model.n_states == (1 if tau == 0.0 else 2)
    np.testing.assert_array_equal(c_meas, model.C)
    n = 40
    y = _response(model, np.ones((n, 1)))[:, 0]
    t = TS * np.arange(n)
    exact = np.where(t >= tau, b / a * (1.0 - np.exp(-a * np.maximum(t - tau, 0.0))), 0.0)
    np.testing.assert_allclose(y, exact, rtol=0, atol=1e-13)


def test_delay_matrices_split_the_sample_and_reject_a_delay_beyond_ts() -> None:
    # Gamma_0 + Gamma_1 is the undelayed Gamma (the input acts over the whole sample
    # either way) and Phi = e^{A Ts}: to round-off (1e-15 relative).
    A = np.array([[0.0, 1.0], [-4.0, -0.4]])
    B = np.array([[0.0], [1.0]])
    phi, g0, g1 = zoh_delay_matrices(A, B, TS, 0.4 * TS)
    phi_ref, gamma_ref = zoh_delay_matrices(A, B, TS, 0.0)[:2]
    np.testing.assert_allclose(phi, phi_ref, rtol=1e-14, atol=1e-16)
    np.testing.assert_allclose(g0 + g1, gamma_ref, rtol=1e-12, atol=1e-17)
    with pytest.raises(InputError, match=r"delay: must be in \[0, Ts = 0.01 s\], got 0.02"):
        zoh_delay_matrices(A, B, TS, 0.02)


def test_lag_state_step_response_closed_form() -> None:
    # An integrator x' = a(t) behind the lag a' = (u - a) / tau: for a unit step,
    # a(t) = 1 - e^{-t/tau} and x(t) = t - tau (1 - e^{-t/tau}). Tolerance 1e-13.
    tau = 0.023
    ss = LoopStateSpace(np.zeros((1, 1)), np.ones((1, 1)), np.eye(1), np.zeros((1, 1)))
    lagged = add_input_lags(ss, [tau])
    assert lagged.n_states == 2
    model, _ = discretize_delayed(lagged, TS)
    n = 50
    y = _response(model, np.ones((n, 1)))[:, 0]
    t = TS * np.arange(n)
    np.testing.assert_allclose(y, t - tau * (1.0 - np.exp(-t / tau)), rtol=0, atol=1e-13)
    # no lag: the same system, nothing added
    assert add_input_lags(ss, [0.0]) is ss


def test_lag_moves_a_feedthrough_into_the_state() -> None:
    # y = D u behind a lag is y = D a: the feedthrough becomes the lag's output row.
    ss = LoopStateSpace(-np.eye(1), np.ones((1, 1)), np.eye(1), np.array([[2.0]]))
    lagged = add_input_lags(ss, [0.01])
    np.testing.assert_array_equal(lagged.D, [[0.0]])
    np.testing.assert_array_equal(lagged.C, [[1.0, 2.0]])


def test_high_pass_state_step_and_decay_closed_form() -> None:
    # y = x with x' = u (a ramp under a unit step): the measurement m = HP(y) is
    # tau (1 - e^{-t/tau}); the physical output stays y = t. From rest with x(0) = 1 and
    # no input, m(t) = e^{-t/tau} (the charge bleeding through R). Tolerance 1e-13.
    tau = 0.05
    ss = LoopStateSpace(np.zeros((1, 1)), np.ones((1, 1)), np.eye(1), np.zeros((1, 1)))
    hp = add_output_high_pass(ss, 0, tau)
    model, c_meas = discretize_delayed(hp, TS)
    n = 60
    t = TS * np.arange(n)
    x = np.zeros(2)
    meas, phys = [], []
    for _ in range(n):
        meas.append(c_meas @ x)
        phys.append(model.C @ x)
        x = model.A @ x + model.B @ np.ones(1)
    np.testing.assert_allclose(np.ravel(meas), tau * (1.0 - np.exp(-t / tau)), atol=1e-13)
    np.testing.assert_allclose(np.ravel(phys), t, atol=1e-13)
    x = np.array([1.0, 0.0])
    decay = []
    for _ in range(n):
        decay.append(float((c_meas @ x)[0]))
        x = model.A @ x
    np.testing.assert_allclose(decay, np.exp(-t / tau), atol=1e-13)
    assert add_output_high_pass(ss, 0, math.inf) is ss


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda ss: add_output_high_pass(ss, 3, 1.0), r"output: must be an output index"),
        (lambda ss: add_output_high_pass(ss, 0, -1.0), r"time_constant: must be a time"),
        (lambda ss: add_output_high_pass(ss, 0, 0.0), r"time_constant: a high-pass"),
        (lambda ss: add_input_lags(ss, [0.1, 0.2]), r"time_constants: must give one per"),
        (lambda ss: add_input_lags(ss, [math.nan]), r"time_constants\[0\]: must be"),
        (lambda ss: discretize_delayed(ss, TS, -0.001), r"delay: must be a time"),
    ],
)
def test_state_blocks_name_a_bad_argument(call, match: str) -> None:
    ss = LoopStateSpace(-np.eye(1), np.ones((1, 1)), np.eye(1), np.zeros((1, 1)))
    with pytest.raises(InputError, match=match):
        call(ss)


# ------------------------------------------------------------------ the design
@pytest.fixture(scope="module")
def paper() -> tuple[RigSpec, AssumedModesModel]:
    rig = RigSpec.paper()
    return rig, AssumedModesModel(rig, 1)


def _steps(mpc: LinearMPC, n: int = 40, seed: int = 3, reference=(0.3958, 0.0)) -> np.ndarray:
    rng = np.random.default_rng(seed)
    mpc.reset()
    r = np.array(reference)
    return np.array([mpc.step(r * 0.9 + 1e-3 * rng.standard_normal(2), r) for _ in range(n)])


def test_ideal_loop_gives_todays_controller_bit_for_bit(paper) -> None:
    # Every imperfection off (ideal LoopOptions, the paper's ideal amplifiers, R = inf):
    # nothing added, every matrix and every step equal to the ideal design's exactly.
    rig, model = paper
    dm = model.discretize(TS)
    today = make_mpc(rig, dm)
    aware = make_mpc(rig, dm, loop=LoopDesign(LoopOptions(), model))
    for attr in ("A", "B", "C", "gain"):
        np.testing.assert_array_equal(
            getattr(aware.estimator, attr), getattr(today.estimator, attr)
        )
    np.testing.assert_array_equal(aware.qp_data.H, today.qp_data.H)
    np.testing.assert_array_equal(aware.qp_data.G_w, today.qp_data.G_w)
    assert not aware.problem.has_rate_bounds
    np.testing.assert_array_equal(_steps(aware), _steps(today))


def _imperfect(rig: RigSpec) -> tuple[RigSpec, LoopOptions]:
    believed = rig.replace(
        amplifier={"motor_time_constant": 3e-3, "motor_slew_rate": 3e3,
                   "piezo_time_constant": 1e-4},
        sensor={"input_resistance": 1e5},
    )  # fmt: skip
    loop = LoopOptions(
        delay=0.006,
        quantizers={
            "v_theta": Quantizer.from_bits(12, -10.0, 10.0),
            "v_oc": Quantizer.from_bits(12, -0.1, 0.1),
        },
    )
    return believed, loop


def test_every_rule_enters_the_design(paper) -> None:
    rig, _ = paper
    believed, loop = _imperfect(rig)
    model = AssumedModesModel(believed, 1)
    mpc = make_mpc(believed, model.discretize(TS), loop=LoopDesign(loop, model))
    names = mpc.estimator.state_names
    # the high-pass's low-passed part, both lags, both delayed inputs, then v_m's integrator
    assert names[4:] == (
        "v_oc_lowpass", "v_m_lag", "v_p_lag", "v_m_prev", "v_p_prev", "d_in[0]"
    )  # fmt: skip
    # slew rates as move bounds S Ts (the piezo's slew is unlimited)
    np.testing.assert_array_equal(mpc.problem.du_max, [3e3 * TS, math.inf])
    np.testing.assert_array_equal(mpc.problem.du_min, [-3e3 * TS, -math.inf])
    # the set point on the converters' levels
    assert mpc.reference_grid == ((20.0 / 4096, -10.0), (0.2 / 4096, -0.1))
    # the filter reads v_oc through the high-pass, the cost weighs the film's own v_oc
    est = mpc.estimator
    j = names.index("v_oc_lowpass")
    assert est.measurement_matrix[1, j] == -1.0 and est.C[1, j] == 0.0


def test_noise_inflation_numbers(paper) -> None:
    # Reference: the arithmetic of the rule. The balanced tuning's encoder sigma is
    # k_theta 1.2e-4 rad; a 12-bit +-10 V converter's step 20 / 4096 V has RMS step /
    # sqrt(12) = 1.4095e-3 V, so the factor is sqrt(1 + (1.4095e-3 / sigma)^2), about 29.5,
    # and "proportional" scales the sensor's sigma by the same factor.
    rig, model = paper
    dm = model.discretize(TS)
    from studies.controllers import _mpc_settings, _tuning

    derived = _mpc_settings(rig, dm, _tuning("balanced"))
    sigma = derived["estimator_options"]["measurement_noise_std"]
    q = Quantizer.from_bits(12, -10.0, 10.0)
    loop = LoopOptions(quantizers={"v_theta": q})
    factor = math.sqrt(1.0 + (q.step / math.sqrt(12.0) / sigma[0]) ** 2)
    assert q.step / math.sqrt(12.0) == pytest.approx(1.40954e-3, rel=1e-5)
    assert factor == pytest.approx(29.53, rel=1e-3)
    for noise, expected in (
        ("proportional", sigma * factor),
        ("per_channel", np.array([sigma[0] * factor, sigma[1]])),
    ):
        _, out = loop_design_settings(LoopDesign(loop, model, noise=noise), rig, dm, derived)
        est = out["estimator_options"]
        np.testing.assert_allclose(est["measurement_noise_std"], expected, rtol=1e-14)
        # "integrator": the v_m disturbance integrator's noise divided by the same factor
        np.testing.assert_allclose(
            est["input_disturbance_noise_std"],
            derived["estimator_options"]["input_disturbance_noise_std"] / factor,
            rtol=1e-14,
        )
    rules = ("delay", "amplifier", "sensor", "noise", "set_point")  # all but "integrator"
    _, out = loop_design_settings(LoopDesign(loop, model, rules=rules), rig, dm, derived)
    np.testing.assert_array_equal(
        out["estimator_options"]["input_disturbance_noise_std"],
        derived["estimator_options"]["input_disturbance_noise_std"],
    )
    # the loop's white noise adds in quadrature too (0.01 V on v_oc: per channel exactly)
    loop = LoopOptions(noise_std=(0.0, 0.01))
    _, out = loop_design_settings(
        LoopDesign(loop, model, noise="per_channel"), rig, dm, derived
    )
    np.testing.assert_allclose(
        out["estimator_options"]["measurement_noise_std"],
        [sigma[0], math.hypot(sigma[1], 0.01)],
        rtol=1e-14,
    )
    assert derived["estimator_options"]["measurement_noise_std"] is sigma  # not changed


def test_state_space_law_agrees_with_step_on_the_augmented_design(paper) -> None:
    # With no constraint active (small measurements about a reference on the grid, moves
    # far inside S Ts = 30 V), the unconstrained law equals LinearMPC.step: 1e-9 V
    # (the QP's solution against a dense solve of the same KKT system).
    rig, _ = paper
    believed, loop = _imperfect(rig)
    model = AssumedModesModel(believed, 1)
    mpc = make_mpc(believed, model.discretize(TS), loop=LoopDesign(loop, model))
    law = linear_controller(mpc)
    rng = np.random.default_rng(7)
    r = np.array([0.0, 0.0])
    Y = 2e-4 * rng.standard_normal((60, 2))
    mpc.reset()
    U = np.array([mpc.step(y, r) for y in Y])
    assert np.max(np.abs(np.diff(U, axis=0))) < 3e3 * TS
    np.testing.assert_allclose(law.simulate(Y, r), U, rtol=0, atol=1e-9)
    assert np.max(np.abs(U)) > 1e-2  # the law does something


def test_reference_is_tracked_on_the_converter_grid(paper) -> None:
    # Two set points within half a step of the same level give the same controller
    # output; the level itself is what the MPC tracks (its G_w acting on the rounded r).
    rig, model = paper
    q = Quantizer.from_bits(12, -10.0, 10.0)
    loop = LoopOptions(quantizers={"v_theta": q})
    mpc = make_mpc(rig, model.discretize(TS), loop=LoopDesign(loop, model))
    level = q(0.0)  # 0 V is a level of a converter symmetric about 0
    y = np.zeros(2)  # at rest: no bound active

    def first(reference: float) -> np.ndarray:
        mpc.reset()
        return mpc.step(y, np.array([reference, 0.0]))

    np.testing.assert_array_equal(first(level - 0.4 * q.step), [0.0, 0.0])
    np.testing.assert_array_equal(first(level + 0.49 * q.step), [0.0, 0.0])
    u = first(level + 0.51 * q.step)  # the next level, tracked as that level
    np.testing.assert_array_equal(u, first(level + q.step))
    assert 0.0 < abs(u[0]) < 50.0


def test_encoder_counts_tracked_in_whole_counts() -> None:
    # An encoder in counts (issue 20) is read in whole counts by the loop: its set point
    # goes on whole counts, with no loop option at all.
    rig = RigSpec.paper().replace(
        sensors=[{"type": "encoder", "name": "theta_counts", "counts_per_rev": 4096}]
    )
    model = AssumedModesModel(rig, 1)
    dm = model.discretize(TS)
    from studies.controllers import _mpc_settings, _tuning

    derived = _mpc_settings(rig, dm, _tuning("balanced"))
    _, out = loop_design_settings(LoopDesign(LoopOptions(), model), rig, dm, derived)
    assert out["reference_grid"] == [None, None, (1.0, 0.0)]


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"rules": ("delay", "latency")}, r"rules: unknown \['latency'\]"),
        ({"rules": "delay"}, r"rules: expected a sequence"),
        ({"noise": "max"}, r"noise: expected one of"),
        ({"model": 3}, r"model: expected the continuous predictor"),
    ],
)
def test_loop_design_names_a_bad_argument(kwargs, match: str) -> None:
    with pytest.raises((InputError, TypeError), match=match):
        LoopDesign(LoopOptions(), **kwargs)


def test_design_refuses_a_delay_beyond_ts_and_a_missing_model(paper) -> None:
    rig, model = paper
    dm = model.discretize(TS)
    with pytest.raises(InputError, match=r"loop.delay: must be in \[0, Ts = 0.01 s\], got 0.02"):
        make_mpc(rig, dm, loop=LoopDesign(LoopOptions(delay=0.02), model))
    with pytest.raises(InputError, match=r"model: the loop-aware design needs the continuous"):
        make_mpc(rig, dm, loop=LoopDesign(LoopOptions(delay=0.005)))
    with pytest.raises(InputError, match=r"model: the continuous predictor .* 6 states"):
        make_mpc(rig, dm, loop=LoopDesign(LoopOptions(delay=0.005), AssumedModesModel(rig, 2)))


def test_reference_grid_is_checked() -> None:
    model = AssumedModesModel(RigSpec.paper(), 1).discretize(TS)
    with pytest.raises(MPCError, match=r"reference_grid: expected 2 entries"):
        LinearMPC(model, 10, 2, reference_grid=[(0.0, 0.0), None])
    with pytest.raises(MPCError, match=r"reference_grid: expected 2 entries"):
        LinearMPC(model, 10, 2, reference_grid=[None])


def test_estimator_measurement_matrix_default_is_c() -> None:
    # Giving C itself as the measurement matrix is the default filter, exactly.
    model = AssumedModesModel(RigSpec.paper(), 1).discretize(TS)
    a = KalmanEstimator(model, input_disturbances=(0,), output_disturbances=())
    b = KalmanEstimator(
        model, input_disturbances=(0,), output_disturbances=(), measurement_matrix=model.C
    )
    np.testing.assert_array_equal(a.gain, b.gain)
    np.testing.assert_array_equal(a.C, b.C)
    np.testing.assert_array_equal(a.measurement_matrix, a.C)


def test_mpc_kind_setting_and_the_run(paper) -> None:
    # controller.loop_aware through a run: on the paper's ideal rig and loop the same
    # controller as the default design; a bad value names the key.
    from studies.build import build_controller
    from studies.run import RunSpec

    base = RunSpec.from_dict({})
    aware = base.with_changes({"controller.loop_aware": True})
    np.testing.assert_array_equal(
        _steps(build_controller(aware)), _steps(build_controller(base))
    )
    delayed = aware.with_changes({"loop.delay": 0.005})
    assert "v_m_prev" in build_controller(delayed).estimator.state_names
    assert "v_m_prev" not in build_controller(
        base.with_changes({"loop.delay": 0.005})
    ).estimator.state_names
    with pytest.raises(InputError, match=r"loop_aware"):
        base.with_changes({"controller.loop_aware": 1})


def test_assumed_loop_is_one_fixed_design(paper) -> None:
    # controller.assumed_loop = "coarse_adc": 12-bit converters assumed on both channels,
    # the noise and integrator rules only, whatever the run's loop: no added state, no
    # grid, the filter's sigmas times the 12-bit encoder's factor (29.53, as above).
    from studies.build import build_controller
    from studies.run import RunSpec

    base = RunSpec.from_dict({})
    ideal = build_controller(base)
    fixed = base.with_changes({"controller.assumed_loop": "coarse_adc"})
    other = fixed.with_changes({"loop.delay": 0.004, "loop.v_theta_bits": 16})
    a, b = build_controller(fixed), build_controller(other)
    assert a.estimator.state_names == ideal.estimator.state_names
    assert a.reference_grid == (None, None)
    np.testing.assert_array_equal(a.estimator.gain, b.estimator.gain)  # the run's loop unused
    assert not np.allclose(a.estimator.gain, ideal.estimator.gain)
    with pytest.raises(InputError, match=r"assumed_loop: must be one of \['coarse_adc'\]"):
        base.with_changes({"controller.assumed_loop": "fine"})
    with pytest.raises(InputError, match=r"assumed_loop: a fixed design .* loop_aware"):
        fixed.with_changes({"controller.loop_aware": True})


def test_assumed_loop_noise_numbers(paper) -> None:
    from studies.controllers import _mpc_settings, _tuning
    from studies.loop_design import assumed_loop_design

    rig, model = paper
    dm = model.discretize(TS)
    derived = _mpc_settings(rig, dm, _tuning("balanced"))
    sigma = derived["estimator_options"]["measurement_noise_std"]
    believed, design = assumed_loop_design("coarse_adc", rig, model)
    assert believed is rig and design.rules == ("noise", "integrator")
    _, out = loop_design_settings(design, believed, dm, derived)
    q = Quantizer.from_bits(12, -10.0, 10.0)
    factor = math.sqrt(1.0 + (q.step / math.sqrt(12.0) / sigma[0]) ** 2)
    np.testing.assert_allclose(
        out["estimator_options"]["measurement_noise_std"], sigma * factor, rtol=1e-14
    )
    assert "reference_grid" not in out and "du_max" not in out
    with pytest.raises(InputError, match=r"assumed_loop: expected one of"):
        assumed_loop_design("fine", rig, model)


def test_array_rig_gets_delay_states_for_every_input(tmp_path) -> None:
    # A rig with a second actuator and sensors (issue 20; tests/test_arrays.py's file):
    # one delayed input per input, no grid without converters, and the law still equal to
    # the steps (1e-9 V, as above).
    from tests.test_arrays import ARRAY_FILE

    path = tmp_path / "array.toml"
    path.write_text(ARRAY_FILE)
    rig = RigSpec.from_toml(path)
    model = AssumedModesModel(rig, 2)
    mpc = make_mpc(rig, model.discretize(TS), loop=LoopDesign(LoopOptions(delay=0.003), model))
    names = mpc.estimator.state_names
    assert [n for n in names if n.endswith("_prev")] == ["v_m_prev", "v_p_prev", "v_p2_prev"]
    assert mpc.reference_grid == (None,) * len(rig.output_names)
    law = linear_controller(mpc)
    rng = np.random.default_rng(2)
    Y = 1e-4 * rng.standard_normal((30, len(rig.output_names)))
    r = np.zeros(len(rig.output_names))
    mpc.reset()
    U = np.array([mpc.step(y, r) for y in Y])
    np.testing.assert_allclose(law.simulate(Y, r), U, rtol=0, atol=1e-9)
