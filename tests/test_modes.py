"""Clamped-free modes: roots of (14), frequencies (15), stable evaluation of (13)."""

from __future__ import annotations

import numpy as np
import pytest

from fem_plant.rig import RigSpec
from reduced_model.modes import ClampedFreeModes, clamped_free_roots

# Table I of the paper: lambda_i (printed for L = 1 m, i.e. lambda_i L) and omega_i (rad/s).
TABLE_I_LAMBDA = np.array([1.8751, 4.6940, 7.8547, 10.9955])
TABLE_I_OMEGA = np.array([9.7474, 61.0838, 171.0406, 335.1738])


def _gauss(length: float, n: int = 400) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre nodes and weights on [0, length]: an independent integrator."""
    x, w = np.polynomial.legendre.leggauss(n)
    return 0.5 * length * (x + 1.0), 0.5 * length * w


def test_roots_match_table_i_to_four_decimals() -> None:
    # Table I truncates (4.69409 is printed 4.6940), so the printed digits are matched
    # when the root lies within one unit of the 4th decimal above them.
    roots = clamped_free_roots(4)
    assert np.all(roots - TABLE_I_LAMBDA >= 0.0)
    assert np.all(roots - TABLE_I_LAMBDA < 1e-4)
    # docs/modeling.md R gives them rounded: 1.8751, 4.6941, 7.8548, 10.9955.
    np.testing.assert_allclose(roots, [1.8751, 4.6941, 7.8548, 10.9955], atol=5e-5)


def test_roots_satisfy_the_frequency_equation_and_approach_the_asymptote() -> None:
    roots = clamped_free_roots(30)
    # 1 + cos z cosh z = 0, scaled by cosh z (the residual of (14) itself is ~cosh z * eps).
    # The residual is limited by the rounding of z itself (|d/dz cos z| <= 1): 4 ulp.
    residual = np.cos(roots) + 1.0 / np.cosh(roots)
    assert np.all(np.abs(residual) <= 4 * np.finfo(float).eps * roots)
    # For large i, lambda_i L -> (2i - 1) pi / 2.
    i = np.arange(1, 31)
    assert abs(roots[-1] - (2 * 30 - 1) * np.pi / 2) < 1e-12
    assert np.all(np.diff(roots) > 2.8)  # distinct roots, none skipped or repeated
    assert np.all((roots > (i - 1) * np.pi) & (roots < i * np.pi))


def test_clamped_frequencies_match_table_i(paper_rig: RigSpec) -> None:
    # (15) with Table II. docs/modeling.md E5: Table I sits about 0.015 % below (15); 0.05 %.
    beam = paper_rig.beam
    modes = ClampedFreeModes(beam.length, 4)
    omega = np.sqrt(beam.bending_stiffness / beam.mass_per_length) * modes.beta**2
    np.testing.assert_allclose(omega, TABLE_I_OMEGA, rtol=5e-4)
    np.testing.assert_allclose(omega, [9.749, 61.10, 171.07, 335.2], rtol=2e-4)  # modeling.md R


@pytest.mark.parametrize("derivative", [0, 2])
def test_orthogonality_for_ten_modes_proves_stable_evaluation(derivative: int) -> None:
    # int phi_i phi_j = L delta_ij and int phi_i'' phi_j'' = beta_i^4 L delta_ij, by
    # 400-point Gauss-Legendre (exact to ~1e-14 for these smooth integrands). 1e-9
    # relative: the textbook form (13) misses it by orders of magnitude from mode 7 on.
    length = 1.3
    modes = ClampedFreeModes(length, 10)
    s, w = _gauss(length)
    p = modes.shapes(s, derivative)
    gram = (p * w[:, None]).T @ p
    scale = np.sqrt(np.outer(np.diag(gram), np.diag(gram)))
    np.testing.assert_allclose(gram / scale, np.eye(10), atol=1e-9)
    expected = modes.norm if derivative == 0 else modes.curvature_norm
    np.testing.assert_allclose(np.diag(gram), expected, rtol=1e-9)


def test_textbook_form_fails_the_orthogonality_check() -> None:
    # The reason for the rewrite, and proof that the check above can fail: (13) with
    # sigma computed literally loses digits as e^(bL) grows (mode 10: ~1e-3 pointwise,
    # ~5e-6 in the Gram matrix here), far outside the 1e-9 the stable form meets.
    modes = ClampedFreeModes(1.0, 10)
    s, w = _gauss(1.0)
    b = modes.beta
    sigma = (np.sinh(b) - np.sin(b)) / (np.cosh(b) + np.cos(b))
    z = s[:, None] * b
    textbook = np.cosh(z) - np.cos(z) - sigma * (np.sinh(z) - np.sin(z))
    gram = (textbook * w[:, None]).T @ textbook
    assert np.max(np.abs(gram - np.eye(10))) > 1e-7
    assert np.max(np.abs(textbook[:, -1] - modes.shapes(s)[:, -1])) > 1e-5


def test_boundary_conditions_hold_for_twelve_modes() -> None:
    # (12): phi(0) = phi'(0) = 0, phi''(L) = phi'''(L) = 0 (relative to beta^k).
    modes = ClampedFreeModes(0.8, 12)
    b = modes.beta
    np.testing.assert_allclose(modes.shapes(0.0)[0], 0.0, atol=1e-13)
    np.testing.assert_allclose(modes.shapes(0.0, 1)[0] / b, 0.0, atol=1e-13)
    np.testing.assert_allclose(modes.shapes(0.8, 2)[0] / b**2, 0.0, atol=1e-12)
    np.testing.assert_allclose(modes.shapes(0.8, 3)[0] / b**3, 0.0, atol=1e-12)


def test_derivatives_match_finite_differences() -> None:
    modes = ClampedFreeModes(1.0, 5)
    s = np.linspace(0.1, 0.9, 7)
    h = 1e-6
    for k in range(3):
        fd = (modes.shapes(s + h, k) - modes.shapes(s - h, k)) / (2 * h)
        # Central differences with h = 1e-6: truncation ~h^2 beta^(k+3), rounding ~eps/h.
        scale = modes.beta ** (k + 1)
        np.testing.assert_allclose(fd / scale, modes.shapes(s, k + 1) / scale, atol=1e-7)


def test_closed_form_integrals_match_quadrature() -> None:
    # int phi = 2 sigma/beta and int s phi = 2/beta^2 (from phi'''' = beta^4 phi).
    length = 1.0
    modes = ClampedFreeModes(length, 10)
    s, w = _gauss(length)
    p = modes.shapes(s)
    np.testing.assert_allclose(w @ p, modes.integral, rtol=1e-10)
    np.testing.assert_allclose((w * s) @ p, modes.first_moment, rtol=1e-10)


def test_bad_arguments() -> None:
    with pytest.raises(ValueError, match=r"^n: must be an integer >= 1, got 0"):
        clamped_free_roots(0)
    with pytest.raises(ValueError, match="length"):
        ClampedFreeModes(-1.0, 3)
    modes = ClampedFreeModes(1.0, 3)
    with pytest.raises(ValueError, match="derivative"):
        modes.shapes(0.5, 4)
    with pytest.raises(ValueError, match=r"s must lie in \[0, L"):
        modes.shapes(1.5)
