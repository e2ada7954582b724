"""Beam mesh: node positions with a node at every film end, otherwise as uniform as possible."""

from __future__ import annotations

import numpy as np

from fem_plant.errors import InputError
from fem_plant.rig import RigSpec
from mpc.validation import check_integer

__all__ = ["beam_breakpoints", "beam_mesh", "minimum_elements"]


def beam_breakpoints(rig: RigSpec) -> np.ndarray:
    """Positions that must be nodes: root, tip and the ends of the films the rig has, m.

    Positions are measured from the hub axis. They are also where the section may change
    (:meth:`fem_plant.rig.RigSpec.segment_breakpoints`, docs/modeling.md I6), so every element
    lies in one segment and has one section.

    Returns
    -------
    ndarray, shape (n_breakpoints,)
        Sorted, distinct positions (ends closer than 1e-9 * L are merged), m.
    """
    return rig.segment_breakpoints()


def minimum_elements(rig: RigSpec) -> int:
    """Fewest elements that still put a node at every film end (one per segment)."""
    return len(beam_breakpoints(rig)) - 1


def beam_mesh(rig: RigSpec, n_elements: int) -> np.ndarray:
    """Node positions of an ``n_elements`` mesh of the beam, m from the hub axis.

    The breakpoints of :func:`beam_breakpoints` split the beam into segments, each meshed
    uniformly; the elements are shared out so that the longest element is as short as
    possible (greedy minimax allocation: each extra element goes to the segment whose
    elements are currently longest). Patch quantities (the actuator moments of G3 and the
    sensor slopes of G4) then sit exactly on nodes.

    Parameters
    ----------
    rig : RigSpec
        The rig (beam length, hub radius, film positions).
    n_elements : int
        Number of elements, at least :func:`minimum_elements`.

    Returns
    -------
    ndarray, shape (n_elements + 1,)
        Increasing node positions from ``hub.radius`` to ``hub.radius + beam.length``, m.

    Raises
    ------
    ValueError
        If ``n_elements`` is not an integer or is below the minimum.
    """
    check_integer("n_elements", n_elements)
    breaks = beam_breakpoints(rig)
    lengths = np.diff(breaks)
    n_min = len(lengths)
    if n_elements < max(1, n_min):
        raise InputError(
            f"n_elements must be >= {max(1, n_min)} (one element per segment between the "
            f"film ends and beam ends at {breaks.tolist()} m), got {n_elements!r}"
        )
    counts = np.ones(len(lengths), dtype=int)
    for _ in range(int(n_elements) - n_min):
        counts[int(np.argmax(lengths / counts))] += 1
    nodes = [breaks[:1]]
    for a, b, k in zip(breaks[:-1], breaks[1:], counts, strict=True):
        nodes.append(np.linspace(a, b, k + 1)[1:])
    return np.concatenate(nodes)
