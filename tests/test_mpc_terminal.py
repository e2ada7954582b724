"""The terminal cost (mpc.terminal): the infinite-horizon tail of cost (35).

References, none of them mpc.terminal:

* dynamic programming: with m = p, the finite-horizon problem plus the exact tail *is*
  the infinite-horizon problem, so its first move must equal the first move of the same
  problem over a horizon so long that the rest is negligible (p = m = 1500 steps, 15 s,
  without a terminal cost), on the paper's 1-mode model with its v_m disturbance state;
* the tail's value, summed term by term along the closed loop of the tail's own gain
  (4000 steps) from the state at the end of a plan;
* the steady-state target, checked against the model's equations.
"""

from __future__ import annotations

import numpy as np
import pytest

from fem_plant.rig import RigSpec
from mpc import KalmanEstimator, LinearMPC, MPCError
from mpc.terminal import terminal_cost
from reduced_model import AssumedModesModel

SU = np.array([100.0, 400.0])  # input scales, V (the amplifier spans)
SY = np.array([0.3979, 0.0284])  # output scales, V (studies.controllers' values)
MW = np.array([0.3, 0.55])


@pytest.fixture(scope="module")
def model():
    return AssumedModesModel(RigSpec.paper(), n_modes=1).discretize(0.01)


def _estimator(model):
    return KalmanEstimator(model, output_disturbances=(), input_disturbances=(0,))


def _unconstrained_first_input(mpc: LinearMPC, x_a, u_prev, r) -> np.ndarray:
    """u(k) of the unconstrained optimum, V, from the condensed QP."""
    q = mpc.qp_data
    g = q.G_w @ np.concatenate([x_a, u_prev, r]) + q.g0
    z = -np.linalg.solve(q.H, g)
    return z[: mpc.nu] * SU


def _state(est, seed: int = 3):
    rng = np.random.default_rng(seed)
    n_a = est.A.shape[0]
    return rng.normal(scale=0.02, size=n_a), np.array([4.0, -30.0]), np.array([0.3, 0.002])


def test_tail_is_the_infinite_horizon(model) -> None:
    """m = p = 40 with the tail vs p = m = 1500 without: same first move to 1e-9 V.

    1500 steps of 10 ms: the slowest closed-loop pole of the tail's gain has |z| < 0.99,
    so what lies beyond is below 0.99**1500 ~ 3e-7 of the start, squared in the cost.
    """
    est = _estimator(model)
    x_a, u_prev, r = _state(est)
    kw = dict(move_weights=MW, input_scale=SU, output_scale=SY, estimator=est)
    short = LinearMPC(model, 40, 40, terminal_weight=1.0, **kw)
    long = LinearMPC(model, 1500, 1500, **kw)
    u_short = _unconstrained_first_input(short, x_a, u_prev, r)
    u_long = _unconstrained_first_input(long, x_a, u_prev, r)
    np.testing.assert_allclose(u_short, u_long, rtol=0, atol=1e-9)
    # and the tail changes the answer (the test would pass vacuously otherwise)
    plain = LinearMPC(model, 40, 40, **kw)
    assert np.max(np.abs(_unconstrained_first_input(plain, x_a, u_prev, r) - u_long)) > 1e-2


def test_cost_includes_the_tail_summed_along_its_own_loop(model) -> None:
    """CondensedQP.cost with the tail = finite cost + the tail summed over 4000 steps.

    The tail sums outputs y(k+p+1), ... and moves du(k+p), ... of the tail's own gain
    from the state the plan leaves at k+p; relative tolerance 1e-9 (the loop's largest
    pole has |z| < 0.99: 0.99**8000 is negligible).
    """
    est = _estimator(model)
    x_a, u_prev, r = _state(est, 5)
    p, m = 70, 5
    kw = dict(move_weights=MW, input_scale=SU, output_scale=SY, estimator=est)
    mpc = LinearMPC(model, p, m, terminal_weight=1.0, **kw)
    plain = LinearMPC(model, p, m, **kw)
    U = np.array([[10.0, 50.0], [12.0, 40.0], [5.0, 0.0], [1.0, -20.0], [0.0, 3.0]])
    R = np.tile(r, (p, 1))
    with_tail = mpc.qp_data.cost(U, x_a, u_prev, R)
    finite = plain.qp_data.cost(U, x_a, u_prev, R)
    # independent tail: step the augmented model, then the tail's LQR
    A, B, C = est.A, est.B, est.C
    n = est.n_model_states
    x = x_a.copy()
    for j in range(p):
        x = A @ x + B @ U[min(j, m - 1)]
    tc = terminal_cost(A, B, C, n, np.ones(2), MW, SU, SY)
    dr = np.concatenate([x_a[n:], r])
    x_ss, u_ss = tc.target_x @ dr, tc.target_u @ dr
    u = U[-1].copy()
    tail = 0.0
    for _ in range(4000):
        xi = np.concatenate([x[:n] - x_ss, (u - u_ss) / SU])
        du_s = -tc.gain @ xi
        u = u + du_s * SU
        x = A @ x + B @ u
        e = (C @ x - r) / SY
        tail += float(e @ e + (MW * du_s) @ (MW * du_s))
    assert with_tail == pytest.approx(finite + tail, rel=1e-9)
    assert tail > 1e-3 * finite  # the plan leaves something for the tail to pay


def test_target_solves_the_steady_state_equations(model) -> None:
    """x_ss = A_m x_ss + B u_ss + A_md d and C x = r, to 1e-12 (linear algebra)."""
    est = _estimator(model)
    n = est.n_model_states
    tc = terminal_cost(est.A, est.B, est.C, n, np.ones(2), MW, SU, SY)
    d, r = np.array([1.7]), np.array([0.3, 0.01])
    x_ss = tc.target_x @ np.concatenate([d, r])
    u_ss = tc.target_u @ np.concatenate([d, r])
    x_full = np.concatenate([x_ss, d])
    np.testing.assert_allclose((est.A @ x_full + est.B @ u_ss)[:n], x_ss, atol=1e-12)
    np.testing.assert_allclose(est.C @ x_full, r, atol=1e-12)
    # the v_m disturbance is cancelled by the motor input at rest (hub velocity 0)
    assert u_ss[0] == pytest.approx(-d[0], abs=1e-9)
    assert np.all(np.linalg.eigvalsh(tc.P_tail) > -1e-9)


@pytest.mark.parametrize("bad", [-1.0, float("nan"), float("inf"), "0.1", True])
def test_bad_terminal_weight_is_named(model, bad) -> None:
    with pytest.raises(MPCError, match="terminal_weight"):
        LinearMPC(model, terminal_weight=bad)


def test_terminal_cost_needs_positive_move_weights(model) -> None:
    with pytest.raises(MPCError, match=r"terminal_weight.*move_weights"):
        LinearMPC(
            model,
            move_weights=(0.0, 0.1),
            input_weights=(0.1, 0.1),
            terminal_weight=0.5,
        )


def test_zero_terminal_weight_is_the_paper_cost(model) -> None:
    """terminal_weight = 0 builds the very same QP as before (bitwise)."""
    a = LinearMPC(model, move_weights=MW, input_scale=SU, output_scale=SY)
    b = LinearMPC(model, move_weights=MW, input_scale=SU, output_scale=SY, terminal_weight=0.0)
    assert a.qp_data.terminal is None
    np.testing.assert_array_equal(a.qp_data.H, b.qp_data.H)
    np.testing.assert_array_equal(a.qp_data.G_w, b.qp_data.G_w)
