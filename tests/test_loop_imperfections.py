"""The loop's imperfections (docs/modeling.md I1, I2, I7), each against its closed form.

I1 computational delay: on the linear plant, tau_d = Ts is the undelayed response shifted
by one sample (exactly), and a fractional tau_d is the exact discretization with a
fractional delay (Astrom and Wittenmark, Computer-Controlled Systems, sec. 2.3), evaluated
here by an eigendecomposition, independently of the plant's Pade matrix exponential.
I2 quantization: error within half a step, a ramp's mean error 0 and RMS step/sqrt(12).
I7 sensor electronics: the RC high-pass's response to a sine (corner at 1/(2 pi R C_c)),
and the decay exp(-t/RC) of a static v_oc.
"""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest
import scipy.signal

from fem_plant import FemPlant, InputError, RigSpec, RigSpecError
from reduced_model import AssumedModesModel, LinearPlant
from studies.harness import OpenLoop, simulate
from studies.loop import LoopOptions, Piece, Quantizer, SampledLoop, sample_pieces

TS = 0.01


def _input_sequence(n: int, seed: int = 1) -> np.ndarray:
    """Seeded random [v_m, v_p] per sample, V: a rich open-loop input."""
    rng = np.random.default_rng(seed)
    return np.column_stack([rng.uniform(-20.0, 20.0, n), rng.uniform(-150.0, 150.0, n)])


def _open_loop(u: np.ndarray) -> OpenLoop:
    return OpenLoop(lambda t: u[min(round(t / TS), len(u) - 1)], TS)


# ---------------------------------------------------------------------- I1: delay
def _modal(a: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    lam, vec = np.linalg.eig(a)
    return lam, vec, np.linalg.inv(vec)


def _exp_and_integral(modal, b: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """e^(A h) and int_0^h e^(A s) ds B from A's eigendecomposition (zero eigenvalue: h)."""
    lam, vec, inv = modal
    e = np.exp(lam * h)
    small = np.abs(lam) * h < 1e-12
    g = np.where(small, h, np.expm1(lam * h) / np.where(small, 1.0, lam))
    return (vec * e) @ inv, ((vec * g) @ inv @ b)


def _delayed_discretization(a, b, Ts, tau):
    """x_{k+1} = Phi x_k + Gamma1 u_{k-1} + Gamma0 u_k for an input delayed by tau in [0, Ts]:

    Phi = e^(A Ts), Gamma0 = int_0^(Ts - tau) e^(A s) ds B,
    Gamma1 = e^(A (Ts - tau)) int_0^tau e^(A s) ds B.
    """
    modal = _modal(a)
    phi, _ = _exp_and_integral(modal, b, Ts)
    e_rest, gamma0 = _exp_and_integral(modal, b, Ts - tau)
    _, g_tau = _exp_and_integral(modal, b, tau)
    return phi.real, gamma0.real, (e_rest @ g_tau).real


@pytest.mark.parametrize("substeps", [1, 2])
def test_delay_of_one_sample_is_the_response_shifted_by_one_sample(substeps: int) -> None:
    # The plant gets the same inputs over the same steps, one sample later, from rest that
    # a zero input keeps exactly: the records are equal bit for bit, shifted.
    model = AssumedModesModel(RigSpec.paper(), 4)
    u = _input_sequence(60)
    ideal = simulate(LinearPlant(model), _open_loop(u), [0, 0], 0.5, TS, substeps=substeps)
    late = simulate(
        LinearPlant(model),
        _open_loop(u),
        [0, 0],
        0.5,
        TS,
        substeps=substeps,
        loop=LoopOptions(delay=TS),
    )
    for name, values in late.signals.items():
        np.testing.assert_array_equal(values[substeps:], ideal.signals[name][:-substeps])
        np.testing.assert_array_equal(values[: substeps + 1], 0.0)
    np.testing.assert_array_equal(late.command, ideal.command)  # what the controller sent
    assert late.meta["loop"] == {"delay": TS, "applied_delay_s": TS}


def test_delay_of_one_sample_on_the_fem_truth() -> None:
    # The FEM truth is time-invariant under the motor drive, so the same shift holds up to
    # the round-off of its different absolute times (measured 1e-14 of the signals; 1e-10
    # leaves room for other BLAS builds and would catch any misplaced input sample).
    rig = RigSpec.paper()
    u = _input_sequence(30)
    ideal = simulate(FemPlant(rig), _open_loop(u), [0, 0], 0.2, TS)
    late = simulate(FemPlant(rig), _open_loop(u), [0, 0], 0.2, TS, loop=LoopOptions(delay=TS))
    for name in ("theta", "tip_deflection", "v_oc", "v_m", "v_p"):
        scale = np.max(np.abs(ideal.signals[name]))
        np.testing.assert_allclose(
            late.signals[name][1:], ideal.signals[name][:-1], rtol=0, atol=1e-10 * scale
        )


@pytest.mark.parametrize(("tau_fraction", "substeps"), [(0.3, 1), (0.5, 2), (0.77, 4)])
def test_fractional_delay_matches_the_delay_augmented_discrete_model(
    tau_fraction: float, substeps: int
) -> None:
    # A closed loop (proportional hub and sensor feedback, so u depends on y) on the linear
    # plant against the same loop on the delay-augmented discrete model z = [x, u_prev],
    # every plant record included: at t_k + s the state is e^(A s) x_k plus the ZOH of
    # u_{k-1} until tau and of u_k after it. The two evaluations of the same exact solution
    # (the plant's Pade expm of each step, the eigendecomposition here) agree to round-off
    # (measured 1e-13 of the signals); 1e-9 would catch a step misplaced by 1e-9 Ts.
    rig = RigSpec.paper()
    model = AssumedModesModel(rig, 2)
    a, b, c, _ = model.state_space(("v_theta", "v_oc", "theta"))
    tau = tau_fraction * TS
    gains = np.array([60.0, -5e3])  # V/V on the v_theta error and on v_oc

    class Feedback:
        def reset(self, u0=None) -> None:
            pass

        def step(self, y: np.ndarray, r: np.ndarray) -> np.ndarray:
            return gains * (np.asarray(r) - y)

    ref = [rig.hub.encoder_gain * 0.5, 0.0]
    run = simulate(
        LinearPlant(model),
        Feedback(),
        ref,
        1.0,
        TS,
        substeps=substeps,
        loop=LoopOptions(delay=tau),
    )
    assert run.completed and run.meta["loop"]["applied_delay_s"] == tau

    modal = _modal(a)
    phi, gamma0, gamma1 = _delayed_discretization(a, b, TS, tau)
    h = TS / substeps
    x, u_prev = np.zeros(a.shape[0]), np.zeros(2)
    states = [x]
    for k in range(run.command.shape[0]):
        y = c[:2] @ x
        np.testing.assert_allclose(run.measurement[k], y, rtol=0, atol=1e-12)
        u = gains * (np.asarray(ref) - y)
        for j in range(1, substeps + 1):  # the records inside the sample
            s = j * h
            e_s, g_s = _exp_and_integral(modal, b, s)
            if s <= tau:
                xs = e_s @ x + g_s @ u_prev
            else:
                e_r, g_r = _exp_and_integral(modal, b, s - tau)
                _, g_t = _exp_and_integral(modal, b, tau)
                xs = e_s @ x + e_r @ g_t @ u_prev + g_r @ u
            states.append(xs.real)
        x, u_prev = phi @ x + gamma1 @ u_prev + gamma0 @ u, u
        np.testing.assert_allclose(states[-1], x, rtol=1e-10, atol=1e-13)
    expected = np.array(states) @ c.T
    for i, name in enumerate(("v_theta", "v_oc", "theta")):
        scale = np.max(np.abs(expected[:, i]))
        np.testing.assert_allclose(run.signals[name], expected[:, i], rtol=0, atol=1e-9 * scale)
    # The loop moved (a real test of the timing): the hub went most of the way to 0.5 rad.
    assert run.signals["theta"][-1] > 0.3


def test_sample_pieces_split_the_step_the_delay_falls_in() -> None:
    pieces, applied = sample_pieces(0.01, 5, 0.0043)
    assert applied == 0.0043
    assert [p.previous for p in pieces] == [True, True, True, False, False, False]
    assert [p.recorded for p in pieces] == [True, True, False, True, True, True]
    assert [p.dt for p in pieces] == pytest.approx([0.002, 0.002, 0.0003, 0.0017, 0.002, 0.002])
    assert math.fsum(p.dt for p in pieces) == pytest.approx(0.01, rel=1e-15)
    # No delay: exactly today's loop (substeps equal steps of Ts / substeps, current input).
    ideal, applied = sample_pieces(0.01, 3, 0.0)
    assert ideal == tuple(Piece(0.01 / 3, False, True) for _ in range(3)) and applied == 0.0


def test_a_delay_within_min_step_of_a_step_boundary_is_that_boundary() -> None:
    # The FEM refuses steps below min_step (2e-7 s by default): a delay that would leave a
    # shorter piece is realised at the nearest boundary (0 and Ts included), never split.
    min_step = 2e-7
    for delay, expected in [(1e-9, 0.0), (0.004 + 1e-7, 0.004), (0.01 - 1e-7, 0.01)]:
        pieces, applied = sample_pieces(0.01, 5, delay, min_step)
        assert applied == pytest.approx(expected, abs=1e-18)
        assert len(pieces) == 5 and all(p.recorded for p in pieces)
    pieces, applied = sample_pieces(0.01, 5, 0.004 + 3e-7, min_step)  # long enough: split
    assert len(pieces) == 6 and min(p.dt for p in pieces) >= min_step
    # A plant without min_step (the linear plant) splits down to round-off (1e-9 Ts).
    assert len(sample_pieces(0.01, 5, 0.004 + 1e-10)[0]) == 6


def test_tiny_delays_on_the_fem_round_to_its_step_grid() -> None:
    rig = RigSpec.paper()
    u = _input_sequence(10)
    ideal = simulate(FemPlant(rig), _open_loop(u), [0, 0], 0.05, TS)
    tiny = simulate(FemPlant(rig), _open_loop(u), [0, 0], 0.05, TS, loop=LoopOptions(delay=1e-9))
    assert tiny.meta["loop"] == {"delay": 1e-9, "applied_delay_s": 0.0}
    for name, values in ideal.signals.items():
        np.testing.assert_array_equal(tiny.signals[name], values)
    # Just above min_step (2e-7 s): split, and the FEM integrates the short piece.
    short = simulate(FemPlant(rig), _open_loop(u), [0, 0], 0.05, TS, loop=LoopOptions(delay=3e-7))
    assert short.completed and short.meta["loop"]["applied_delay_s"] == 3e-7


@pytest.mark.parametrize("delay", [2e-6, 0.00803, TS - 2e-6])
def test_fractional_delays_near_a_step_boundary_on_the_fem_match_a_fine_reference(
    delay: float,
) -> None:
    # The pieces of these delays used to make the FEM fail within 0.45 s ("Newton did not
    # converge ... reduction of step size reached minimum step size", at t = 0.14, 0.39 and
    # 0.13 s): a short step (the 2e-6 s piece, or a 3e-5 s remainder of the post-jump zone
    # for 8.03 ms) followed by much longer ones every sample, which generalized-alpha's
    # unresolved axial modes do not survive (docs/fem_plant.md, "Step-size changes").
    # Reference: the same loop on the FEM at h = 2.5e-4 s, jump split in 16, full Newton at
    # 1e-8. Seeded random inputs jumping at every sample: within 1 % of each signal's
    # maximum (measured at most 0.7 %, the default's documented accuracy for such inputs).
    rig = RigSpec.paper()
    u = _input_sequence(50)
    loop = LoopOptions(delay=delay)
    run = simulate(FemPlant(rig), _open_loop(u), [0, 0], 0.45, TS, loop=loop)
    fine = FemPlant(
        rig, step_size=2.5e-4, jump_substeps=16, modified_newton=False, newton_tolerance=1e-8
    )
    ref = simulate(fine, _open_loop(u), [0, 0], 0.45, TS, loop=loop)
    assert run.completed and ref.completed, run.error
    for name in ("theta", "tip_deflection", "v_oc"):
        err = np.max(np.abs(run.signals[name] - ref.signals[name]))
        assert err < 1e-2 * np.max(np.abs(ref.signals[name])), (name, err)


def test_the_imperfections_study_s_failing_delay_completes_in_closed_loop() -> None:
    # The study's case: the paper's ideal rig, PI controller, 57 deg step, only the 8.03 ms
    # computational delay. The FEM failed at t = 0.50 s; 0.6 s now completes, with the hub
    # on its way to the set point (PI: 0.57 rad at 0.5 s).
    from studies.build import build_run, simulate_run
    from studies.run import RunSpec

    config = {
        "plant": "fem",
        "controller": {"kind": "pi"},
        "manoeuvre": {"set_point_deg": 57.0, "duration": 0.6},
        "loop": {"delay": 0.00803},
    }
    run = simulate_run(build_run(RunSpec.from_dict(config)))
    assert run.completed, run.error
    assert 0.3 < run.signals["theta"][-1] < math.radians(57.0)


def test_delay_must_be_within_one_sample() -> None:
    plant = LinearPlant(AssumedModesModel(RigSpec.paper(), 1))
    with pytest.raises(InputError, match=r"^loop\.delay: must be in \[0, Ts = 0\.01 s\]"):
        simulate(plant, _open_loop(np.zeros((1, 2))), [0, 0], 0.1, TS, loop=LoopOptions(0.02))
    with pytest.raises(InputError, match=r"^delay: must be a non-negative"):
        LoopOptions(delay=-1e-3)
    with pytest.raises(InputError, match=r"^delay: must be a real number"):
        LoopOptions(delay="1 ms")


# ---------------------------------------------------------------------- I2: quantization
def test_quantizer_error_is_within_half_a_step_and_a_ramp_averages_out() -> None:
    # A slow ramp over many levels (not aligned with them) samples the rounding error as
    # a uniform variable on [-step/2, step/2): mean 0, RMS step/sqrt(12). The ramp covers
    # n = 2222 steps at 1000 points per step; the two partial steps at its ends bias the
    # mean by at most step/n and the mean square by at most 2/n of step^2/12.
    q = Quantizer(step=1e-3)
    x = np.linspace(-0.98765, 1.23456, 2_222_001)
    err = q(x) - x
    n_steps = (x[-1] - x[0]) / q.step
    assert np.max(np.abs(err)) <= 0.5 * q.step * (1 + 1e-9)
    assert abs(np.mean(err)) <= q.step / n_steps
    assert np.sqrt(np.mean(err**2)) == pytest.approx(q.step / math.sqrt(12), rel=1 / n_steps)
    assert q(0.0) == 0.0 and q(0.0004) == 0.0 and q(0.0006) == pytest.approx(1e-3)  # mid-tread


def test_bits_over_a_range_give_2_to_the_bits_levels_and_saturate() -> None:
    q = Quantizer.from_bits(12, -10.0, 10.0)
    assert q.step == 20.0 / 4096
    levels = np.unique(q(np.linspace(-12.0, 12.0, 1_000_001)))
    assert levels.size == 4096
    assert levels[0] == -10.0 and levels[-1] == pytest.approx(10.0 - q.step, abs=1e-12)
    assert q(50.0) == levels[-1] and q(-50.0) == -10.0  # saturation at the range ends
    assert q(0.0) == 0.0
    x = np.linspace(-9.9, 9.9, 100_001)
    assert np.max(np.abs(q(x) - x)) <= 0.5 * q.step * (1 + 1e-9)
    # A step with a range: levels lower + i step up to upper, both ends levels.
    r = Quantizer(step=0.25, lower=-1.0, upper=1.0)
    assert (r(-3.0), r(0.1), r(0.13), r(3.0)) == (-1.0, 0.0, 0.25, 1.0)


def test_the_loop_quantizes_after_the_noise_as_an_adc() -> None:
    # Same seed: the noisy measurement of the ideal loop, quantized, is exactly what the
    # quantized loop read (noise first, then the converter); the plant is untouched.
    rig = RigSpec.paper()
    model = AssumedModesModel(rig, 2)
    u = np.tile([40.0, 100.0], (50, 1))
    noise = LoopOptions(noise_std=(2e-4, 1e-5))
    qt, qs = Quantizer.from_bits(12, -2.0, 2.0), Quantizer(step=5e-5)
    runs = [
        simulate(LinearPlant(model), _open_loop(u), [0, 0], 0.5, TS, loop=opts, seed=3)
        for opts in (noise, noise.replace(quantizers={"v_theta": qt, "v_oc": qs}))
    ]
    np.testing.assert_array_equal(runs[1].measurement[:, 0], qt(runs[0].measurement[:, 0]))
    np.testing.assert_array_equal(runs[1].measurement[:, 1], qs(runs[0].measurement[:, 1]))
    for name in runs[0].signals:
        np.testing.assert_array_equal(runs[0].signals[name], runs[1].signals[name])
    # The noise-free error against the plant's true signal is within half a step.
    clean = simulate(
        LinearPlant(model),
        _open_loop(u),
        [0, 0],
        0.5,
        TS,
        loop=LoopOptions(quantizers={"v_theta": qt, "v_oc": qs}),
    )
    err_t = clean.measurement[:, 0] - clean.signals["v_theta"][:-1]
    err_s = clean.measurement[:, 1] - clean.signals["v_oc"][:-1]
    assert np.max(np.abs(err_t)) <= qt.step / 2 and np.max(np.abs(err_s)) <= qs.step / 2
    assert np.count_nonzero(err_t) > 40  # the signal really was quantized
    # Saturation in the loop: a range of +-0.1 V holds the encoder at its top level.
    sat = Quantizer.from_bits(8, -0.1, 0.1)
    run = simulate(
        LinearPlant(model), _open_loop(u), [0, 0], 0.5, TS,
        loop=LoopOptions(quantizers={"v_theta": sat}),
    )
    assert run.signals["v_theta"][-2] > 0.1 and run.measurement[-1, 0] == sat.highest_level


def test_quantizer_input_errors() -> None:
    for kwargs, match in [
        ({"step": 0.0}, "^step: must be a positive"),
        ({"step": math.nan}, "^step: must be a positive"),
        ({"step": 1e-3, "lower": 1.0, "upper": 0.0}, "^upper: must be at least lower"),
        ({"step": 1e-3, "lower": math.inf}, "^lower: must be"),
        ({"step": True}, "^step: must be a real number"),
    ]:
        with pytest.raises(InputError, match=match):
            Quantizer(**kwargs)
    for bits in (0, 33, 2.5, True):
        with pytest.raises(InputError, match=r"^bits: must be"):
            Quantizer.from_bits(bits, -1.0, 1.0)
    with pytest.raises(InputError, match=r"^range: must be"):
        Quantizer.from_bits(12, 1.0, -1.0)


def test_loop_options_round_trip_through_plain_dicts_and_name_bad_keys() -> None:
    opts = LoopOptions(
        delay=0.004,
        noise_std=(1e-4, 2e-5),
        quantizers={"v_theta": Quantizer.from_bits(16, -10.0, 10.0), "v_oc": Quantizer(step=1e-5)},
    )
    assert LoopOptions.from_dict(opts.to_dict()) == opts
    assert LoopOptions().to_dict() == {} and LoopOptions().is_ideal and not opts.is_ideal
    assert LoopOptions.from_dict(
        {"quantizers": {"v_theta": {"bits": 16, "range": [-10, 10]}}}
    ).quantizers == {"v_theta": Quantizer.from_bits(16, -10.0, 10.0)}
    assert pickle.loads(pickle.dumps(opts)) == opts  # a process pool ships it
    shipped = pickle.loads(pickle.dumps(opts)).quantizers["v_theta"]
    assert shipped(0.3) == opts.quantizers["v_theta"](0.3)
    for data, match in [
        ({"dealy": 0.0}, r"^loop\.dealy: unknown key"),
        ({"delay": -1.0}, r"^loop\.delay: must be"),
        ({"noise_std": [-1.0]}, r"^loop\.noise_std: must be one non-negative number per output"),
        ({"quantizers": {"v_oc": {"bits": 12}}}, r"^loop\.quantizers\.v_oc: must give step"),
        ({"quantizers": {"v_oc": {"step": -1.0}}}, r"^loop\.quantizers\.v_oc\.step: must be"),
    ]:
        with pytest.raises(InputError, match=match):
            LoopOptions.from_dict(data)


def test_noise_is_given_once() -> None:
    plant = LinearPlant(AssumedModesModel(RigSpec.paper(), 1))
    with pytest.raises(InputError, match=r"^noise_std: is given twice"):
        simulate(
            plant,
            _open_loop(np.zeros((1, 2))),
            [0, 0],
            0.1,
            TS,
            noise_std=[1e-3, 0.0],
            loop=LoopOptions(noise_std=(1e-3, 0.0)),
        )


def test_noise_through_the_options_is_the_noise_argument() -> None:
    model = AssumedModesModel(RigSpec.paper(), 1)
    u = np.tile([10.0, 0.0], (20, 1))
    a = simulate(LinearPlant(model), _open_loop(u), [0, 0], 0.2, TS, noise_std=[1e-3, 1e-4])
    b = simulate(
        LinearPlant(model),
        _open_loop(u),
        [0, 0],
        0.2,
        TS,
        loop=LoopOptions(noise_std=(1e-3, 1e-4)),
    )
    np.testing.assert_array_equal(a.measurement, b.measurement)


# ---------------------------------------------------------------------- I7: electronics
class _SinePlant:
    """v_oc = amplitude * sin(omega t) exactly at every step; everything else 0."""

    inputs = ("v_m", "v_p")
    outputs = ("v_theta", "v_oc")

    def __init__(self, rig: RigSpec, omega: float, amplitude: float = 1e-3) -> None:
        self.rig, self.omega, self.amplitude = rig, omega, amplitude
        self.reset()

    def reset(self) -> None:
        self.time, self.clipped, self.clip_count = 0.0, False, 0
        self._signals()

    def _signals(self) -> None:
        self.signals = {name: 0.0 for name in ("theta", "theta_rate", "tip_deflection")}
        self.signals.update(v_theta=0.0, v_m=0.0, v_p=0.0)
        self.signals["v_oc"] = self.amplitude * math.sin(self.omega * self.time)

    def step(self, u: np.ndarray, dt: float) -> np.ndarray:
        self.time += dt
        self._signals()
        return np.array([0.0, self.signals["v_oc"]])


def _rig_with_time_constant(tau: float) -> RigSpec:
    rig = RigSpec.paper()
    return rig.replace(sensor={"input_resistance": tau / rig.sensor.capacitance})


@pytest.mark.parametrize(
    ("omega_tau", "substeps", "delay"),
    [(0.1, 1, 0.0), (1.0, 1, 0.0), (1.0, 10, 0.0), (10.0, 4, 0.0), (1.0, 1, 0.37 * TS)],
)
def test_high_pass_response_to_a_sine_is_the_rc_closed_form(
    omega_tau: float, substeps: int, delay: float
) -> None:
    # m' = -m/tau + v', v = A sin(w t), m(0) = v(0) = 0 has the solution
    # m = alpha (cos w t - e^(-t/tau)) + beta sin w t, alpha = A w tau / (1 + (w tau)^2),
    # beta = A (w tau)^2 / (1 + (w tau)^2): gain w tau / sqrt(1 + (w tau)^2), 1/sqrt(2) and a
    # 45 degree lead at the corner w = 1 / (R C_c). The loop integrates v linear between
    # plant steps of h exactly, so its error is the high-pass of the interpolation error,
    # at most h^2 max|v''| / 8 = h^2 A w^2 / 8 (docs/studies.md): the tolerance. With a
    # delay the plant steps are split at it (h the longest piece) and filtered all the same.
    tau = 0.2
    omega, amp = omega_tau / tau, 1e-3
    rig = _rig_with_time_constant(tau)
    duration = 4.0 if omega_tau < 1 else 2.0
    plant = _SinePlant(rig, omega, amp)
    loop = LoopOptions(delay=delay)
    run = simulate(
        plant, _open_loop(np.zeros((1, 2))), [0, 0], duration, TS, substeps=substeps, loop=loop
    )
    assert run.meta["loop"]["sensor_time_constant_s"] == pytest.approx(tau, rel=1e-15)
    t = run.sample_time
    alpha = amp * omega * tau / (1 + omega_tau**2)
    beta = amp * omega_tau**2 / (1 + omega_tau**2)
    exact = alpha * (np.cos(omega * t) - np.exp(-t / tau)) + beta * np.sin(omega * t)
    h = max(piece.dt for piece in sample_pieces(TS, substeps, delay)[0])
    bound = h**2 * amp * omega**2 / 8
    assert np.max(np.abs(run.measurement[:, 1] - exact)) <= bound + 1e-15
    # The plant's own v_oc is recorded unfiltered.
    np.testing.assert_allclose(run.signals["v_oc"], amp * np.sin(omega * run.time), atol=1e-15)


def test_high_pass_corner_frequency_is_one_over_2_pi_rc() -> None:
    # R = 1 Mohm with Table IV's C_c = 2.7 uF: tau = 2.7 s, corner 0.0589 Hz. At w = 1/tau
    # the steady state (fitted after 25 tau, when e^(-t/tau) < 1e-10) has gain 1/sqrt(2)
    # and a 45 degree lead, to the scheme's bound h^2 w^2 / 8 relative (2e-6 at h = Ts).
    rig = RigSpec.paper().replace(sensor={"input_resistance": 1e6})
    tau = 1e6 * rig.sensor.capacitance
    omega, amp = 1.0 / tau, 1e-3
    plant = _SinePlant(rig, omega, amp)
    run = simulate(plant, _open_loop(np.zeros((1, 2))), [0, 0], 120.0, TS)
    keep = run.sample_time > 25 * tau
    t, m = run.sample_time[keep], run.measurement[keep, 1] / amp
    basis = np.column_stack([np.sin(omega * t), np.cos(omega * t)])
    (s, c), *_ = np.linalg.lstsq(basis, m, rcond=None)
    bound = TS**2 * omega**2 / 8
    assert math.hypot(s, c) == pytest.approx(1 / math.sqrt(2), abs=bound)
    assert math.atan2(c, s) == pytest.approx(math.pi / 4, abs=2 * bound)
    assert omega / (2 * math.pi) == pytest.approx(0.05895, rel=1e-3)


def test_static_sensor_voltage_decays_as_exp_minus_t_over_rc() -> None:
    # The linear plant (free hub) held at the static deflection under v_p = 200 V, as long
    # after an actuator step: v_oc is constant, so the measured voltage is exactly
    # v_oc(0) e^(-t / (R C_c)) (the scheme is exact for a linear v_oc; round-off only).
    tau = 0.5
    rig = _rig_with_time_constant(tau)
    model = AssumedModesModel(rig, 4)
    a, b, _, _ = model.state_space()
    u = np.array([0.0, 200.0])
    x0, *_ = np.linalg.lstsq(a, -b @ u, rcond=None)
    np.testing.assert_allclose(a @ x0 + b @ u, 0.0, atol=1e-10)
    run = simulate(LinearPlant(model, x0=x0), _open_loop(u[None, :]), [0, 0], 2.0, TS, substeps=5)
    v_static = run.signals["v_oc"][0]
    assert abs(v_static) > 1e-3  # the sensor reads the static bending
    np.testing.assert_allclose(run.signals["v_oc"], v_static, rtol=1e-12)
    expected = v_static * np.exp(-run.sample_time / tau)
    np.testing.assert_allclose(run.measurement[:, 1], expected, rtol=1e-12)


def test_fem_sensor_after_an_actuator_step_decays_with_rc_and_matches_an_lti_solver() -> None:
    # FEM truth, clamped hub, 200 V actuator step, heavily damped (zeta_1 = 0.9) so the
    # beam comes to rest: (1) the loop's high-pass of the FEM's v_oc equals scipy's lsim of
    # R C_c s / (1 + R C_c s) on the same records (linear interpolation; an independent
    # LTI solver, to its round-off); (2) once v_oc is static, the measurement decays as
    # exp(-(t - t0) / (R C_c)), to within the motion left (the tolerance is measured:
    # twice the largest change of v_oc after t0, relative to the measured voltage).
    tau = 2.0
    rig = _rig_with_time_constant(tau).replace(damping_ratio=0.9)
    plant = FemPlant(rig, drive="prescribed")
    run = simulate(plant, _open_loop(np.array([[0.0, 200.0]])), [0, 0], 3.0, TS)
    h = scipy.signal.lti([tau, 0.0], [tau, 1.0])
    _, y, _ = scipy.signal.lsim(h, run.signals["v_oc"], run.time)
    np.testing.assert_allclose(run.measurement[:, 1], y[:-1], rtol=0, atol=1e-9 * np.ptp(y))
    t0 = 1.5
    k0 = round(t0 / TS)
    m = run.measurement[k0:, 1]
    v = run.signals["v_oc"][k0:-1]
    tol = 2 * np.max(np.abs(v - v[0])) / np.min(np.abs(m))
    assert tol < 1e-3
    ratio = m / m[0]
    np.testing.assert_allclose(ratio, np.exp(-(run.sample_time[k0:] - t0) / tau), rtol=tol)


def test_sensor_electronics_are_off_by_default_and_need_a_sensor() -> None:
    rig = RigSpec.paper()
    assert rig.sensor.input_resistance == math.inf
    model = AssumedModesModel(rig, 2)
    u = _input_sequence(20)
    plain = simulate(LinearPlant(model), _open_loop(u), [0, 0], 0.2, TS)
    explicit = simulate(LinearPlant(model), _open_loop(u), [0, 0], 0.2, TS, loop=LoopOptions())
    assert "loop" not in plain.meta and "loop" not in explicit.meta
    for name, values in plain.signals.items():
        np.testing.assert_array_equal(explicit.signals[name], values)
    np.testing.assert_array_equal(explicit.measurement, plain.measurement)
    np.testing.assert_array_equal(plain.measurement[:, 1], plain.signals["v_oc"][:-1])
    assert SampledLoop(LoopOptions(), TS, 1, rig=rig.replace(sensor=None)).filters is False
    # The actuator's resistance is not read: only the sensor's.
    loaded = rig.replace(actuator={"input_resistance": 1e3})
    assert SampledLoop(LoopOptions(), TS, 1, rig=loaded).filters is False


def test_input_resistance_is_validated_and_round_trips_through_toml(tmp_path) -> None:
    rig = RigSpec.paper()
    for bad in (0.0, -1.0, math.nan, "1 Mohm", True):
        with pytest.raises(RigSpecError, match=r"^sensor\.input_resistance: must be"):
            rig.replace(sensor={"input_resistance": bad})
    for value in (1e6, math.inf):
        changed = rig.replace(sensor={"input_resistance": value})
        path = tmp_path / "rig.toml"
        changed.to_toml(path)
        assert RigSpec.from_toml(path) == changed
    assert "input_resistance = inf" in rig.to_toml()
    # A rig file that adds a sensor to a bare rig need not give the defaulted field.
    bare = rig.replace(sensor=None)
    fields = {k: v for k, v in rig.sensor.to_dict().items() if k != "input_resistance"}
    assert bare.replace(sensor=fields) == rig
    integer = rig.replace(sensor={"input_resistance": 10_000_000})
    assert isinstance(integer.sensor.input_resistance, float)
