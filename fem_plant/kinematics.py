"""Kinematics of the ANCF cable mesh from nodal coordinates (numpy only, no Exudyn).

Each ``ObjectANCFCable2D`` element interpolates its centre line with cubic Hermite
polynomials of the nodal positions ``r`` and slopes ``r'`` (node type NodePoint2DSlope1);
these helpers evaluate the same interpolation on the plant's state arrays.
"""

from __future__ import annotations

import numpy as np

__all__ = ["angular_momentum", "centre_line", "hermite_basis", "slope_angle_difference"]


def hermite_basis(xi: np.ndarray, length: float) -> np.ndarray:
    """Cubic Hermite shape functions of a cable element.

    Parameters
    ----------
    xi : array_like, shape (n,)
        Normalized positions along the element, 0..1.
    length : float
        Element reference length, m.

    Returns
    -------
    ndarray, shape (n, 4)
        Weights of ``[r_0, r'_0, r_1, r'_1]`` (the slope weights carry the length, m).
    """
    xi = np.asarray(xi, dtype=float)
    return np.stack(
        [
            1.0 - 3.0 * xi**2 + 2.0 * xi**3,
            length * (xi - 2.0 * xi**2 + xi**3),
            3.0 * xi**2 - 2.0 * xi**3,
            length * (-(xi**2) + xi**3),
        ],
        axis=1,
    )


def centre_line(
    positions: np.ndarray, slopes: np.ndarray, lengths: np.ndarray, points_per_element: int
) -> np.ndarray:
    """World coordinates of the deformed centre line.

    Parameters
    ----------
    positions : ndarray, shape (n_nodes, 2)
        Nodal positions, m.
    slopes : ndarray, shape (n_nodes, 2)
        Nodal slope vectors r' (dimensionless).
    lengths : ndarray, shape (n_nodes - 1,)
        Element reference lengths, m.
    points_per_element : int
        Points per element, >= 1 (the element's start node is the first of them).

    Returns
    -------
    ndarray, shape (n_elements * points_per_element + 1, 2)
        Points from root to tip, m.
    """
    xi = np.arange(points_per_element) / points_per_element
    # Every element at once (the Hermite weights of hermite_basis with the lengths
    # broadcast): the same operations in the same order, so the same bits as one element
    # at a time, in a tenth of the time (beam shapes are recorded during studies).
    h = hermite_basis(xi, 1.0)[None, :, :, None]  # (1, P, 4, 1)
    le = np.asarray(lengths, dtype=float)[:, None, None]  # (E, 1, 1)
    points = (
        h[:, :, 0] * positions[:-1, None, :]
        + le * h[:, :, 1] * slopes[:-1, None, :]
        + h[:, :, 2] * positions[1:, None, :]
        + le * h[:, :, 3] * slopes[1:, None, :]
    )
    return np.concatenate([points.reshape(-1, 2), positions[-1:]], axis=0)


# 5-point Gauss-Legendre rule on [0, 1]: exact for the degree-6 integrand r x r_t.
_GAUSS_X, _GAUSS_W = np.polynomial.legendre.leggauss(5)
_GAUSS_X = 0.5 * (_GAUSS_X + 1.0)
_GAUSS_W = 0.5 * _GAUSS_W


def angular_momentum(
    positions: np.ndarray,
    slopes: np.ndarray,
    velocities: np.ndarray,
    slope_rates: np.ndarray,
    lengths: np.ndarray,
    mass_per_length: float | np.ndarray,
) -> float:
    """Angular momentum of the beam about the world origin (z component), kg m^2/s.

    ``H = int rho*A (r x r_t) . e_z dx`` over the reference length, integrated exactly
    (5-point Gauss per element) with the cable's own Hermite interpolation.

    Parameters
    ----------
    positions, slopes, velocities, slope_rates : ndarray, shape (n_nodes, 2)
        Nodal r (m), r' (1), r_t (m/s), r'_t (1/s).
    lengths : ndarray, shape (n_nodes - 1,)
        Element reference lengths, m.
    mass_per_length : float or ndarray, shape (n_nodes - 1,)
        rho*A, kg/m: one value for a uniform beam, or one per element (layered film
        segments, docs/modeling.md I6).
    """
    rho_a = np.broadcast_to(np.asarray(mass_per_length, dtype=float), (len(lengths),))
    total = 0.0
    for e, le in enumerate(lengths):
        s = hermite_basis(_GAUSS_X, le)
        r = (
            s[:, :1] * positions[e]
            + s[:, 1:2] * slopes[e]
            + s[:, 2:3] * positions[e + 1]
            + s[:, 3:4] * slopes[e + 1]
        )
        v = (
            s[:, :1] * velocities[e]
            + s[:, 1:2] * slope_rates[e]
            + s[:, 2:3] * velocities[e + 1]
            + s[:, 3:4] * slope_rates[e + 1]
        )
        cross = r[:, 0] * v[:, 1] - r[:, 1] * v[:, 0]
        total += float(rho_a[e]) * le * float(_GAUSS_W @ cross)
    return total


def slope_angle_difference(slope_start: np.ndarray, slope_end: np.ndarray) -> float:
    """Angle from the tangent ``slope_start`` to ``slope_end``, rad, in (-pi, pi].

    Invariant to a common rigid rotation (the hub angle), and free of angle wrapping (G4).
    """
    cross = slope_start[0] * slope_end[1] - slope_start[1] * slope_end[0]
    dot = slope_start[0] * slope_end[0] + slope_start[1] * slope_end[1]
    return float(np.arctan2(cross, dot))
