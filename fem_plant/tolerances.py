"""Solver tolerances that scale with the rig: the Newton residual's round-off floor.

Exudyn's Newton stops when the residual norm (the L2 norm of the unscaled residual, in
mixed units, N and N m on the ODE2 rows) falls below ``relativeTolerance`` times the step's
initial residual, or below ``absoluteTolerance``. On a step whose load is tiny, the
relative criterion asks for less than round-off and only the absolute one can end Newton,
so the absolute tolerance must sit above the residual's round-off floor. That floor is
set by the cable's axial forces, not by the load: each element evaluates its axial strain
``|r'| - 1`` from the absolute nodal coordinates (up to ``r + L`` in size) times shape
function slopes of size ``1/h_e``, so the strain carries a round-off of about
``eps * x_e / h_e`` and the axial force ``EA`` times that. Summed in the L2 norm over the
elements:

    floor ~ eps * EA * sqrt(sum_e (x_e / h_e)^2),

with ``x_e`` the distance of element e's far end from the hub axis and ``h_e`` its length.
Measured (``tests/test_fem_tolerances.py``, docs/fem_plant.md): the stalled residual of
Newton run to exhaustion is 0.2 to 1.3 times this estimate for the paper's rig, an 8 m
beam, EA x 100, a 3 x thicker beam and a 0.5 m hub radius, meshes of 8 to 64 elements, at
rest, mid-manoeuvre and under both inputs. It does not depend on EI, the length alone or
the density, which is why a fixed tolerance tuned on one rig fails on another mesh or
another EA.
"""

from __future__ import annotations

import math

import numpy as np

from fem_plant.errors import InputError
from fem_plant.rig import RigSpec

__all__ = [
    "NEWTON_ABSOLUTE_TOLERANCE_FACTOR",
    "newton_absolute_tolerance",
    "residual_round_off",
]

#: Default Newton absolute tolerance as a multiple of :func:`residual_round_off`: ten times
#: the estimate, 7.5 times the largest floor measured against it.
NEWTON_ABSOLUTE_TOLERANCE_FACTOR = 10.0


def residual_round_off(rig: RigSpec, node_x: np.ndarray) -> float:
    """Estimated round-off floor of the plant's Newton residual norm, N.

    Parameters
    ----------
    rig : RigSpec
        The rig (axial stiffness EA; per element with ``film_mechanics``).
    node_x : array_like, shape (n_nodes,)
        Node positions from the hub axis, m (:func:`fem_plant.mesh.beam_mesh`).

    Returns
    -------
    float
        ``eps * EA * sqrt(sum_e (x_e / h_e)^2)``, N (module docstring); with layered
        film segments ``eps * sqrt(sum_e (EA_e x_e / h_e)^2)``.
    """
    x = np.asarray(node_x, dtype=float)
    if x.ndim != 1 or x.size < 2 or not np.all(np.diff(x) > 0):
        raise InputError(f"node_x must be an increasing 1-D array of >= 2 positions, got {x!r}")
    h = np.diff(x)
    ea = rig.beam.axial_stiffness
    if rig.film_mechanics:  # layered film segments are stiffer axially (I6): EA per element
        scale = rig.element_sections(x)["axial_stiffness"] / ea
        ratio = math.sqrt(float(np.sum((scale * x[1:] / h) ** 2)))
    else:
        ratio = math.sqrt(float(np.sum((x[1:] / h) ** 2)))
    return float(np.finfo(float).eps * ea * ratio)


def newton_absolute_tolerance(rig: RigSpec, node_x: np.ndarray) -> float:
    """The default Newton absolute tolerance of a rig and mesh, N (residual units).

    ``NEWTON_ABSOLUTE_TOLERANCE_FACTOR * residual_round_off(rig, node_x)``; 3.2e-7 for the
    paper's rig at the default 16 elements, 1.1e-6 for the 8 m beam at 32.
    """
    return NEWTON_ABSOLUTE_TOLERANCE_FACTOR * residual_round_off(rig, node_x)
