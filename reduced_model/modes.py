"""Clamped-free (cantilever) beam modes, equations (12) to (15) of the paper.

The textbook form (13), ``cosh(bx) - cos(bx) - sigma*(sinh(bx) - sin(bx))``, subtracts two
numbers of size ``e^(bL)/2`` that agree to all but a few digits: beyond the sixth mode
(``bL > 20``) it has lost every significant digit. Here the hyperbolic part is rewritten
exactly as

    cosh(z) - sigma*sinh(z) = a * e^(z - bL) + b * e^(-z),
    a = (1 - sigma)/2 * e^(bL) = (e^(-bL) + cos bL + sin bL) / (1 + e^(-2bL) + 2 cos bL e^(-bL)),
    b = (1 + sigma)/2,

in which no term exceeds 2 in size, so every mode is evaluated to machine precision.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq

from fem_plant.errors import InputError, RunError
from mpc.validation import check_integer

__all__ = ["ClampedFreeModes", "SteppedModes", "clamped_free_roots"]


def _frequency_equation(z: float) -> float:
    """(14) divided by cosh(z): cos(z) + 1/cosh(z), free of overflow for any z >= 0."""
    e = math.exp(-z)
    return math.cos(z) + 2.0 * e / (1.0 + e * e)


def clamped_free_roots(n: int) -> np.ndarray:
    """The first ``n`` roots ``lambda_i * L`` of ``1 + cos(z) cosh(z) = 0`` (14).

    Root i lies in ((i - 1) pi, i pi), where the well-scaled form
    ``cos(z) + sech(z)`` changes sign once; it is found by Brent's method to 1e-15.

    Parameters
    ----------
    n : int
        Number of roots, >= 1.

    Returns
    -------
    ndarray, shape (n,)
        ``lambda_i * L`` (dimensionless), ascending: 1.8751, 4.6941, 7.8548, ...
    """
    check_integer("n", n, minimum=1)
    roots = np.empty(int(n))
    for i in range(1, int(n) + 1):
        roots[i - 1] = brentq(
            _frequency_equation, (i - 1) * math.pi, i * math.pi, xtol=1e-15, rtol=1e-15
        )
    return roots


class ClampedFreeModes:
    """The first ``n`` clamped-free mode shapes of a beam of length ``length``.

    ``phi_i(s) = cosh(b_i s) - cos(b_i s) - sigma_i (sinh(b_i s) - sin(b_i s))`` (13),
    with ``s`` measured from the clamped root, ``b_i = lambda_i``. With this
    normalisation ``int_0^L phi_i phi_j ds = L delta_ij``.

    Parameters
    ----------
    length : float
        Beam length L, m.
    n_modes : int
        Number of modes, >= 1.

    Attributes
    ----------
    beta : ndarray, shape (n_modes,)
        Wavenumbers lambda_i, 1/m.
    sigma : ndarray, shape (n_modes,)
        The coefficients sigma_i of (13), dimensionless.
    """

    def __init__(self, length: float, n_modes: int) -> None:
        if not (isinstance(length, int | float) and math.isfinite(length) and length > 0):
            raise InputError(f"length must be positive and finite, got {length!r}")
        self.length = float(length)
        self.n_modes = int(n_modes)
        roots = clamped_free_roots(n_modes)
        self.beta = roots / self.length
        e = np.exp(-roots)
        c, s = np.cos(roots), np.sin(roots)
        denominator = 1.0 + e * e + 2.0 * c * e
        # sigma = (sinh - sin)/(cosh + cos), both scaled by 2 e^(-bL).
        self.sigma = (1.0 - e * e - 2.0 * s * e) / denominator
        self._a = (e + c + s) / denominator
        self._b = 0.5 * (1.0 + self.sigma)

    def shapes(self, s: np.ndarray | float, derivative: int = 0) -> np.ndarray:
        """Mode shapes or their derivatives at positions ``s`` along the beam.

        Parameters
        ----------
        s : array_like, shape (n_points,) or scalar
            Distance from the clamped root, m, in [0, L].
        derivative : {0, 1, 2, 3}
            Order k of the derivative d^k phi / ds^k.

        Returns
        -------
        ndarray, shape (n_points, n_modes)
            ``phi_i^(k)(s)`` in 1/m^k (phi itself is dimensionless).
        """
        if derivative not in (0, 1, 2, 3):
            raise InputError(f"derivative must be 0, 1, 2 or 3, got {derivative!r}")
        s_arr = np.atleast_1d(np.asarray(s, dtype=float))
        if s_arr.ndim != 1:
            raise InputError(f"s must be a scalar or 1-D array, got shape {s_arr.shape}")
        if (
            np.any(~np.isfinite(s_arr))
            or np.any(s_arr < -1e-12 * self.length)
            or np.any(s_arr > self.length * (1 + 1e-12))
        ):
            raise InputError(f"s must lie in [0, L = {self.length}] m, got {s_arr!r}")
        z = s_arr[:, None] * self.beta[None, :]
        bl = self.beta * self.length
        growing = self._a * np.exp(z - bl)
        decaying = self._b * np.exp(-z)
        cz, sz = np.cos(z), np.sin(z)
        if derivative == 0:
            trig = -cz + self.sigma * sz
        elif derivative == 1:
            trig = sz + self.sigma * cz
        elif derivative == 2:
            trig = cz - self.sigma * sz
        else:
            trig = -sz - self.sigma * cz
        sign = -1.0 if derivative % 2 else 1.0
        return self.beta**derivative * (growing + sign * decaying + trig)

    # Closed-form integrals over [0, L], from phi'''' = beta^4 phi and the boundary
    # conditions (12): int phi = -phi'''(0)/beta^4, int s phi = phi''(0)/beta^4.
    @property
    def integral(self) -> np.ndarray:
        """``int_0^L phi_i ds = 2 sigma_i / beta_i``, m; shape (n_modes,)."""
        return 2.0 * self.sigma / self.beta

    @property
    def first_moment(self) -> np.ndarray:
        """``int_0^L s phi_i ds = 2 / beta_i^2``, m^2; shape (n_modes,)."""
        return 2.0 / self.beta**2

    @property
    def norm(self) -> np.ndarray:
        """``int_0^L phi_i^2 ds = L``, m; shape (n_modes,)."""
        return np.full(self.n_modes, self.length)

    @property
    def curvature_norm(self) -> np.ndarray:
        """``int_0^L (phi_i'')^2 ds = beta_i^4 L``, 1/m^3; shape (n_modes,)."""
        return self.beta**4 * self.length

    def tip(self) -> np.ndarray:
        """``phi_i(L)``, dimensionless, shape (n_modes,)."""
        return self.shapes(self.length)[0]

    def gauss_points(self, a: float, b: float) -> tuple[np.ndarray, np.ndarray]:
        """Gauss-Legendre nodes (m) and weights (m) on [a, b] for products of two modes.

        The integrands of :meth:`segment_integrals` are entire functions (exponentials and
        trigonometric functions of wavenumber up to ``2 beta_N``), for which an n-point
        rule converges faster than geometrically once n exceeds about ``beta_N (b - a)``;
        ``n = ceil(beta_N (b - a)) + 24`` points leave an error at rounding level (the
        tests check it against the closed forms and a rule with twice the points).

        Returns
        -------
        nodes, weights : ndarray, shape (n,)
        """
        if not (0.0 <= a < b <= self.length * (1 + 1e-12)):
            raise InputError(f"a, b must satisfy 0 <= a < b <= L = {self.length}, got {a!r}, {b!r}")
        n = math.ceil(float(self.beta[-1]) * (b - a)) + 24
        x, w = np.polynomial.legendre.leggauss(n)
        half = 0.5 * (b - a)
        return a + half * (x + 1.0), half * w

    def segment_integrals(self, a: float, b: float) -> dict[str, np.ndarray]:
        """Integrals of the modes over a part [a, b] of the beam (m from the root).

        For a beam whose section changes along it (layered film segments, I6) the mass
        and stiffness matrices in these modes are sums of such integrals, by Gauss-Legendre
        quadrature (:meth:`gauss_points`).

        Returns
        -------
        dict of ndarray
            ``"mass"``: ``int phi_i phi_j`` (m), ``"curvature"``: ``int phi_i'' phi_j''``
            (1/m^3), both shape (n_modes, n_modes); ``"integral"``: ``int phi_i`` (m),
            ``"first_moment"``: ``int s phi_i`` (m^2), shape (n_modes,).
        """
        s, w = self.gauss_points(a, b)
        phi = self.shapes(s)
        curvature = self.shapes(s, derivative=2)
        return {
            "mass": phi.T @ (w[:, None] * phi),
            "curvature": curvature.T @ (w[:, None] * curvature),
            "integral": w @ phi,
            "first_moment": (w * s) @ phi,
        }


class SteppedModes:
    """The first ``n`` clamped-free modes of a stepped beam: the beam's own, exactly.

    For a beam whose section changes along it (the layered film segments of
    docs/modeling.md I6) these are the exact eigenfunctions of ``(EI w'')'' = omega^2 rho A
    w`` with ``w = w' = 0`` at the root and ``EI w'' = (EI w'')' = 0`` at the tip, so the
    assumed-modes matrices stay diagonal (the modes are mass and stiffness orthogonal)
    and the clamped frequencies are exact for any N, as for the uniform beam. On segment
    k (``xi`` from its start, wavenumber ``beta_k^4 = rho A_k omega^2 / EI_k``)

        phi(xi) = A_k e^(-beta_k xi) + B_k e^(beta_k (xi - l_k)) + C_k cos(beta_k xi)
                  + D_k sin(beta_k xi),

    whose four functions are bounded by 1 on the segment, so the linear system of the
    boundary and continuity conditions (w, w', EI w'', (EI w'')' continuous at each step)
    is well conditioned for any mode number (a transfer matrix loses every digit once
    ``beta L`` exceeds about 35). A frequency is a sign change of the system's determinant
    (scanned, then Brent's method); the mode is its null vector. Normalised like
    :class:`ClampedFreeModes`: ``int_0^L phi_i^2 ds = L``, with the sign of its
    ``phi_i(L)``, so a uniform beam gives the same modes.

    Parameters
    ----------
    lengths, bending_stiffness, mass_per_length : sequence of float
        Segments from the root: length (m), EI (N m^2), rho A (kg/m).
    n_modes : int
        Number of modes, >= 1.

    Attributes
    ----------
    omega : ndarray, shape (n_modes,)
        Clamped-free frequencies, rad/s.
    beta : ndarray, shape (n_modes,)
        Largest wavenumber of each mode over the segments, 1/m.
    edges : ndarray, shape (n_segments + 1,)
        Segment ends from the root, m.
    """

    def __init__(
        self,
        lengths: np.ndarray,
        bending_stiffness: np.ndarray,
        mass_per_length: np.ndarray,
        n_modes: int,
    ) -> None:
        self._l = np.asarray(lengths, dtype=float)
        self._ei = np.asarray(bending_stiffness, dtype=float)
        self._rho = np.asarray(mass_per_length, dtype=float)
        n_seg = self._l.size
        if n_seg == 0 or self._ei.shape != (n_seg,) or self._rho.shape != (n_seg,):
            raise InputError(
                "lengths, bending_stiffness and mass_per_length must be 1-D of one length, "
                f"got shapes {self._l.shape}, {self._ei.shape}, {self._rho.shape}"
            )
        for name, v in (
            ("lengths", self._l),
            ("bending_stiffness", self._ei),
            ("mass_per_length", self._rho),
        ):
            if not np.all(np.isfinite(v) & (v > 0.0)):
                raise InputError(f"{name} must be positive and finite, got {v!r}")
        check_integer("n_modes", n_modes, minimum=1)
        self.n_modes = int(n_modes)
        self.edges = np.concatenate([[0.0], np.cumsum(self._l)])
        self.length = float(self.edges[-1])
        self._speed = np.sqrt(self._ei / self._rho)  # omega = beta^2 sqrt(EI / rho A)
        self.omega = self._frequencies()
        self._coef = np.array([self._null_vector(w) for w in self.omega])  # (N, n_seg, 4)
        self.beta = np.array([self._beta(w).max() for w in self.omega])
        # Normalise: int phi^2 = L, and the sign of (13)'s phi_i(L), (-1)^(i+1).
        for i in range(self.n_modes):
            norm = 0.0
            for a, b in self._pieces():
                x, w = self.gauss_points(a, b)
                norm += float(w @ self._eval(i, x, 0) ** 2)
            scale = math.sqrt(self.length / norm)
            if self._eval(i, np.array([self.length]), 0)[0] * (-1) ** i < 0.0:
                scale = -scale
            self._coef[i] *= scale

    def _pieces(self) -> list[tuple[float, float]]:
        return list(zip(self.edges[:-1].tolist(), self.edges[1:].tolist(), strict=True))

    def _beta(self, omega: float) -> np.ndarray:
        return np.sqrt(omega / self._speed)

    def _system(self, omega: float) -> np.ndarray:
        """Boundary and continuity conditions in the 4 n_seg coefficients (rows scaled)."""
        beta = self._beta(omega)
        n_seg = self._l.size
        one, zero = np.ones(n_seg), np.zeros(n_seg)
        q = np.exp(-beta * self._l)
        c, s = np.cos(beta * self._l), np.sin(beta * self._l)
        # [w, w' / beta, w'' / beta^2, w''' / beta^3] per coefficient [A, B, C, D], at the
        # segment's start (xi = 0) and end (xi = l): shape (n_seg, 4, 4).
        at_start = np.array(
            [[one, q, one, zero], [-one, q, zero, one], [one, q, -one, zero], [-one, q, zero, -one]]
        ).transpose(2, 0, 1)
        at_end = np.array(
            [[q, one, c, s], [-q, one, -s, c], [q, one, -c, -s], [-q, one, s, -c]]
        ).transpose(2, 0, 1)
        m = np.zeros((4 * n_seg, 4 * n_seg))
        m[0, 0:4] = at_start[0, 0]  # w(0) = 0
        m[1, 0:4] = at_start[0, 1]  # w'(0) = 0
        row = 2
        for k in range(n_seg - 1):
            # w, w', EI w'', EI w''' continuous; each row divided by its larger scale.
            for order in range(4):
                left = beta[k] ** order * (self._ei[k] if order >= 2 else 1.0)
                right = beta[k + 1] ** order * (self._ei[k + 1] if order >= 2 else 1.0)
                big = max(left, right)
                m[row, 4 * k : 4 * k + 4] = (left / big) * at_end[k, order]
                m[row, 4 * k + 4 : 4 * k + 8] = -(right / big) * at_start[k + 1, order]
                row += 1
        m[row, -4:] = at_end[-1, 2]  # EI w''(L) = 0
        m[row + 1, -4:] = at_end[-1, 3]  # EI w'''(L) = 0
        return m

    def _determinant(self, omega: float) -> float:
        return float(np.linalg.det(self._system(omega)))

    def _frequencies(self) -> np.ndarray:
        # Mode i lies between (15) for a uniform beam with the lowest EI and the highest
        # rho A and with the highest EI and the lowest rho A (Rayleigh's quotient is
        # monotonic in both). Scan that range 0.5 % apart (consecutive frequencies of a
        # beam differ by far more) for sign changes, then Brent.
        slow = math.sqrt(float(self._ei.min() / self._rho.max()))
        fast = math.sqrt(float(self._ei.max() / self._rho.min()))
        roots_l = clamped_free_roots(self.n_modes)
        start = 0.9 * (roots_l[0] / self.length) ** 2 * slow
        top = 1.1 * (roots_l[-1] / self.length) ** 2 * fast
        count = math.ceil(math.log(top / start) / math.log(1.005)) + 1
        grid = np.geomspace(start, top, count)
        values = np.array([self._determinant(w) for w in grid])
        roots: list[float] = []
        for k in range(grid.size - 1):
            if values[k] * values[k + 1] < 0.0:
                root = brentq(self._determinant, grid[k], grid[k + 1], xtol=1e-13, rtol=1e-15)
                roots.append(root)
                if len(roots) == self.n_modes:
                    return np.array(roots)
        raise RunError(  # pragma: no cover - the scan covers mode n's bounds
            f"found {len(roots)} of {self.n_modes} stepped-beam frequencies below {top} rad/s"
        )

    def _null_vector(self, omega: float) -> np.ndarray:
        _, _, vt = np.linalg.svd(self._system(omega))
        return vt[-1].reshape(self._l.size, 4)

    def _eval(self, i: int, s: np.ndarray, derivative: int) -> np.ndarray:
        """Mode i's derivative of order ``derivative`` at ``s`` (m from the root)."""
        seg = np.clip(np.searchsorted(self.edges, s, side="right") - 1, 0, self._l.size - 1)
        beta = self._beta(self.omega[i])[seg]
        xi = s - self.edges[seg]
        a, b, c, d = self._coef[i][seg].T
        decay = np.exp(-beta * xi)
        rise = np.exp(beta * (xi - self._l[seg]))
        cz, sz = np.cos(beta * xi), np.sin(beta * xi)
        sign = -1.0 if derivative % 2 else 1.0  # d^k/dxi^k e^(-beta xi) = (-beta)^k e^(...)
        trig = (c * cz + d * sz, -c * sz + d * cz, -c * cz - d * sz, c * sz - d * cz)[derivative]
        return beta**derivative * (sign * a * decay + b * rise + trig)

    def shapes(self, s: np.ndarray | float, derivative: int = 0) -> np.ndarray:
        """Mode shapes or their derivatives at ``s`` (m from the root), shape (n, n_modes).

        At a step between segments the segment that starts there is evaluated (w and w'
        are continuous; w'' jumps by the ratio of the EIs, (EI w'')' is continuous).
        """
        if derivative not in (0, 1, 2, 3):
            raise InputError(f"derivative must be 0, 1, 2 or 3, got {derivative!r}")
        s_arr = np.atleast_1d(np.asarray(s, dtype=float))
        if (
            s_arr.ndim != 1
            or np.any(~np.isfinite(s_arr))
            or np.any(s_arr < -1e-12 * self.length)
            or np.any(s_arr > self.length * (1 + 1e-12))
        ):
            raise InputError(f"s must lie in [0, L = {self.length}] m, got {s_arr!r}")
        return np.stack([self._eval(i, s_arr, derivative) for i in range(self.n_modes)], axis=1)

    def tip(self) -> np.ndarray:
        """``phi_i(L)``, dimensionless, shape (n_modes,)."""
        return self.shapes(self.length)[0]

    def gauss_points(self, a: float, b: float) -> tuple[np.ndarray, np.ndarray]:
        """Gauss-Legendre nodes and weights (m) on [a, b], a part of one segment.

        As :meth:`ClampedFreeModes.gauss_points`, with the largest wavenumber of mode N.
        """
        if not (0.0 <= a < b <= self.length * (1 + 1e-12)):
            raise InputError(f"a, b must satisfy 0 <= a < b <= L = {self.length}, got {a!r}, {b!r}")
        n = math.ceil(float(self.beta[-1]) * (b - a)) + 24
        x, w = np.polynomial.legendre.leggauss(n)
        half = 0.5 * (b - a)
        return a + half * (x + 1.0), half * w

    def segment_integrals(self, a: float, b: float) -> dict[str, np.ndarray]:
        """As :meth:`ClampedFreeModes.segment_integrals`, for [a, b] within one segment."""
        return ClampedFreeModes.segment_integrals(self, a, b)  # type: ignore[arg-type]
