"""Drawing the beam: points along the deformed centre line, films, rigid beam, tip, hub.

Pure NumPy geometry for the Rerun recording (``studies.recording``) and any plot: all
arrays time-first, positions in m in the world frame.
"""

from __future__ import annotations

import numpy as np

from fem_plant.rig import RigSpec

__all__ = [
    "arc_length",
    "hub_circle",
    "magnify",
    "patch_lines",
    "points_along",
    "rigid_lines",
    "tip_points",
]

#: Points drawn along each film.
_PATCH_POINTS = 16


def arc_length(shapes: np.ndarray, length: float) -> np.ndarray:
    """Material coordinate of every polyline point, from the root, m.

    The cumulative chord length along each centre line, rescaled so the tip is at
    ``length`` (the beam is inextensible to the accuracy that matters for drawing).

    Parameters
    ----------
    shapes : ndarray, shape (S, n_points, 2)
        Centre lines from root to tip, m.
    length : float
        Beam length L, m.

    Returns
    -------
    ndarray, shape (S, n_points)
        Increasing from 0 to ``length`` along each row.
    """
    seg = np.linalg.norm(np.diff(shapes, axis=1), axis=2)
    s = np.concatenate([np.zeros((shapes.shape[0], 1)), np.cumsum(seg, axis=1)], axis=1)
    total = s[:, -1:]
    return s * (length / np.where(total > 0, total, 1.0))


def points_along(shapes: np.ndarray, s: np.ndarray, s_query: np.ndarray) -> np.ndarray:
    """Linear interpolation of each polyline at the material coordinates ``s_query``.

    Parameters
    ----------
    shapes : ndarray, shape (S, n_points, 2)
        Polylines, m.
    s : ndarray, shape (S, n_points)
        Their increasing material coordinates (:func:`arc_length`), m.
    s_query : ndarray, shape (m,)
        Where to evaluate (clipped to each row's range), m.

    Returns
    -------
    points : ndarray, shape (S, m, 2)
    tangents : ndarray, shape (S, m, 2)
        Unit direction of the segment each point lies on.
    """
    n = shapes.shape[1]
    idx = (s[:, :, None] <= s_query[None, None, :]).sum(axis=1) - 1  # (S, m)
    idx = np.clip(idx, 0, n - 2)
    rows = np.arange(shapes.shape[0])[:, None]
    p0, p1 = shapes[rows, idx], shapes[rows, idx + 1]
    s0, s1 = s[rows, idx], s[rows, idx + 1]
    frac = np.clip((s_query[None, :] - s0) / np.where(s1 > s0, s1 - s0, 1.0), 0.0, 1.0)
    points = p0 + frac[..., None] * (p1 - p0)
    d = p1 - p0
    tangents = d / np.maximum(np.linalg.norm(d, axis=2, keepdims=True), 1e-300)
    return points, tangents


def patch_lines(
    shapes: np.ndarray, rig: RigSpec, start: float, end: float, face_sign: int
) -> np.ndarray:
    """A film's outline on the deformed beam, offset to its face for visibility.

    Parameters
    ----------
    shapes : ndarray, shape (S, n_points, 2)
        Centre lines from the root (at ``rig.hub.radius``) to the tip, world frame, m.
    rig : RigSpec
        Beam length and hub radius, m.
    start, end : float
        The film's ends, measured from the hub axis along the beam, m.
    face_sign : int
        +1 for the +y face, -1 for the -y face: the side of the centre line it is drawn on.

    Returns
    -------
    ndarray, shape (S, 16, 2)
        Points between the film's ends along each centre line, offset by 1 % of the beam
        length along the local normal (the true film thickness is invisible at this scale).
    """
    root = rig.hub.radius
    s = arc_length(shapes, rig.beam.length)
    s_query = np.linspace(start - root, end - root, _PATCH_POINTS)
    points, tangents = points_along(shapes, s, s_query)
    normals = np.stack([-tangents[..., 1], tangents[..., 0]], axis=-1)
    return points + face_sign * 0.01 * rig.beam.length * normals


def rigid_lines(theta: np.ndarray, rig: RigSpec) -> np.ndarray:
    """The undeformed beam at hub angles ``theta`` (rad): shape (S, 2, 2), m, world frame."""
    radii = np.array([rig.hub.radius, rig.hub.radius + rig.beam.length])
    direction = np.stack([np.cos(theta), np.sin(theta)], axis=-1)  # (S, 2)
    return radii[None, :, None] * direction[:, None, :]


def tip_points(
    theta: np.ndarray, tip_deflection: np.ndarray, rig: RigSpec, scale: float = 1.0
) -> np.ndarray:
    """The deflected tip in world coordinates, m, shape (N, 2).

    ``R(theta) @ [r + L, scale * w(L)]`` with the hub-frame tip deflection ``w(L)`` (m)
    taken as transverse (small deflection; the axial shortening is of second order).
    """
    c, s = np.cos(theta), np.sin(theta)
    x, w = rig.hub.radius + rig.beam.length, scale * np.asarray(tip_deflection, dtype=float)
    return np.stack([c * x - s * w, s * x + c * w], axis=-1)


def magnify(shapes: np.ndarray, theta: np.ndarray, rig: RigSpec, scale: float) -> np.ndarray:
    """Centre lines with their deformation from the rigid beam multiplied by ``scale``.

    Parameters
    ----------
    shapes : ndarray, shape (S, n_points, 2)
        Centre lines from root to tip, world frame, m.
    theta : ndarray, shape (S,)
        Hub angle at each shape, rad (the rigid beam's direction).
    rig : RigSpec
        Hub radius and beam length, m.
    scale : float
        1 returns ``shapes`` unchanged.

    Returns
    -------
    ndarray, shape (S, n_points, 2)
        ``rigid + scale * (shape - rigid)``, the rigid point at each point's material
        coordinate (:func:`arc_length`), m.
    """
    if scale == 1.0:
        return shapes
    s = arc_length(shapes, rig.beam.length) + rig.hub.radius
    direction = np.stack([np.cos(theta), np.sin(theta)], axis=-1)[:, None, :]
    rigid = s[..., None] * direction
    return rigid + scale * (shapes - rigid)


def hub_circle(rig: RigSpec) -> np.ndarray:
    """The hub outline: its radius, or 3 % of the beam length when it is (near) zero, m."""
    radius = max(rig.hub.radius, 0.03 * rig.beam.length)
    phi = np.linspace(0.0, 2.0 * np.pi, 49)
    return radius * np.stack([np.cos(phi), np.sin(phi)], axis=1)
