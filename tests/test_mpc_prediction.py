"""Condensed prediction matrices against stepping the model (reference: direct simulation).

Tolerance 1e-10 relative: both sides are the same sums of products of O(1) numbers over at
most 12 steps, so they agree to round-off.
"""

from __future__ import annotations

import numpy as np
import pytest
from mpc_reference import random_model, simulate_outputs

from mpc import prediction_matrices
from mpc.prediction import blocking_matrix


@pytest.mark.parametrize(("p", "m"), [(1, 1), (5, 1), (8, 3), (12, 12)])
def test_prediction_matches_simulation(p: int, m: int) -> None:
    rng = np.random.default_rng(10 + p + m)
    model = random_model(rng, n=4, nu=2, ny=3)
    pm = prediction_matrices(model.A, model.B, model.C, p, m)
    assert pm.Phi.shape == (p * 3, 4)
    assert pm.Psi.shape == (p * 3, m * 2)
    for _ in range(3):
        x0 = rng.standard_normal(4)
        U = rng.standard_normal((m, 2))
        Y_ref = simulate_outputs(model, x0, U, p)
        Y = (pm.Phi @ x0 + pm.Psi @ U.ravel()).reshape(p, 3)
        np.testing.assert_allclose(Y, Y_ref, rtol=1e-10, atol=1e-10 * np.abs(Y_ref).max())


def test_blocking_holds_the_last_input() -> None:
    """MATLAB blocking: inputs k+j for j >= m equal input k+m-1, so moves after m are zero."""
    p, m, nu = 7, 3, 2
    T = blocking_matrix(p, m, nu)
    U = np.arange(1.0, 1.0 + m * nu)
    applied = (T @ U).reshape(p, nu)
    np.testing.assert_array_equal(applied[:m], U.reshape(m, nu))
    np.testing.assert_array_equal(applied[m:], np.tile(U[-nu:], (p - m, 1)))
    moves = np.diff(applied, axis=0)
    np.testing.assert_array_equal(moves[m - 1 :], 0.0)


def test_blocking_in_the_prediction() -> None:
    """Psi equals the unblocked Gamma fed with the held inputs (moves after m are zero)."""
    rng = np.random.default_rng(3)
    model = random_model(rng)
    p, m = 9, 2
    pm = prediction_matrices(model.A, model.B, model.C, p, m)
    U = rng.standard_normal(m * 2)
    full = np.concatenate([U, np.tile(U[-2:], p - m)])
    np.testing.assert_allclose(pm.Psi @ U, pm.Gamma @ full, rtol=1e-12, atol=1e-12)
