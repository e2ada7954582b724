"""Layered sections of the film-covered beam segments, and the films' coupling coefficients.

docs/modeling.md I6. With ``RigSpec.film_mechanics`` off (the default, G3) every segment
has the bare beam's section and the films act only through the G3 moment pair and the G4
slope difference, with the thin-film arm ``t_b / 2``. With it on, a segment covered by one
or both films is a layered (composite) Euler-Bernoulli section:

* the beam layer (E, rho, width b, thickness t_b) centred on ``y = 0``, and each film
  (E_c, rho_c, W_c, t_c) perfectly bonded on its face, its mid-plane at
  ``y_c = face_sign (t_b + t_c) / 2`` (no bond layer);
* mass per length ``rho A = sum rho_k A_k``, axial stiffness ``EA = sum E_k A_k``;
* neutral axis ``y_n = sum E_k A_k y_k / EA`` (transformed section: it moves toward the
  stiffer, thicker side), and bending stiffness about it
  ``EI = sum E_k (W_k t_k^3 / 12 + A_k (y_k - y_n)^2)``.

The films' couplings follow from the same laminate theory (strain ``eps(y) = eps_0 -
(y - y_n) w''`` in a section with no axial force). A film's free strain
``Lambda = d31 v / t_c`` (positive ``v_p`` extends the actuator, the paper's sign) gives
the force ``E_c W_c d31 v`` at its mid-plane: about the neutral axis a moment
``c_a = d31 E_c W_c (y_c - y_n)`` per volt (the G3 pair on that segment) and, since the
axial force vanishes, a uniform extension ``eps_0 = d31 E_c W_c v / EA`` of the segment.
The sensor's charge integrates its mid-plane strain, ``v_oc = (d31_s E_s W_s / C_s) int
eps(y_s) dx``, so on each segment ``v_oc`` gets ``-(d31_s E_s W_s / C_s)(y_s - y_n)
(w'(end) - w'(start))`` (the G4 slope difference with the arm ``y_s - y_n``) and, where the
actuator covers the sensor, the extension ``eps_0``: a feedthrough from ``v_p`` that does
not go through bending. For a thin film (``t_c -> 0``: ``y_n -> 0``) the arms tend to
``face_sign t_b / 2``, G3's and G4's; the extension does not vanish (``eps_0`` does not
depend on ``t_c``): G3 and G4 keep only the bending part of the actuator's force, and
film mechanics brings the extension with the films' stiffness (docs/modeling.md I6 gives
its size).

This module works on primitives (layers, positions, coefficients) and knows nothing of the
rig: :class:`~fem_plant.rig.RigSpec` reads its films and beam into them
(``RigSpec.sections``, ``RigSpec.film_coupling``, ``RigSpec.element_sections``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from fem_plant.errors import InputError

__all__ = [
    "FILM_NAMES",
    "BeamSegment",
    "CouplingSegment",
    "FilmCoupling",
    "Layer",
    "LayeredSection",
    "merge_breakpoints",
    "merge_couplings",
    "segment_properties",
]

#: Film names in the order a rig lists them (``RigSpec.actuator``, ``RigSpec.sensor``).
FILM_NAMES = ("actuator", "sensor")


@dataclass(frozen=True)
class Layer:
    """One layer of a section: a rectangle of one material, bending about the z axis."""

    name: str
    """``"beam"``, ``"actuator"`` or ``"sensor"``."""
    youngs_modulus: float
    """Young's modulus, Pa."""
    density: float
    """Mass density, kg/m^3."""
    width: float
    """Width, m."""
    thickness: float
    """Thickness (in the bending direction y), m."""
    offset: float
    """y of the layer's mid-plane from the beam's mid-plane, m (+y: the ``face_sign = +1`` side)."""

    @property
    def area(self) -> float:
        """Cross-section area, m^2."""
        return self.width * self.thickness


@dataclass(frozen=True)
class LayeredSection:
    """A perfectly bonded stack of layers (transformed-section Euler-Bernoulli theory)."""

    layers: tuple[Layer, ...]
    """The layers; the first is the beam."""

    def __post_init__(self) -> None:
        if not self.layers:
            raise InputError("layers must hold at least one layer, got none")

    @property
    def axial_stiffness(self) -> float:
        """EA = sum E_k A_k, N."""
        return math.fsum(k.youngs_modulus * k.area for k in self.layers)

    @property
    def mass_per_length(self) -> float:
        """rho A = sum rho_k A_k, kg/m."""
        return math.fsum(k.density * k.area for k in self.layers)

    @property
    def neutral_axis(self) -> float:
        """y_n = sum E_k A_k y_k / EA, m from the beam's mid-plane."""
        if len(self.layers) == 1:
            return self.layers[0].offset
        moment = math.fsum(k.youngs_modulus * k.area * k.offset for k in self.layers)
        return moment / self.axial_stiffness

    @property
    def bending_stiffness(self) -> float:
        """EI about the neutral axis, sum E_k (W_k t_k^3 / 12 + A_k (y_k - y_n)^2), N m^2."""
        if len(self.layers) == 1:  # the bare beam: exactly BeamSpec.bending_stiffness
            k = self.layers[0]
            return k.youngs_modulus * (k.width * k.thickness**3 / 12.0)
        y_n = self.neutral_axis
        return math.fsum(
            k.youngs_modulus * (k.width * k.thickness**3 / 12.0 + k.area * (k.offset - y_n) ** 2)
            for k in self.layers
        )

    def layer(self, name: str) -> Layer:
        """The layer called ``name``."""
        for k in self.layers:
            if k.name == name:
                return k
        raise InputError(f"name: no layer {name!r} in this section, got {name!r}")

    def arm(self, name: str) -> float:
        """Signed distance of layer ``name``'s mid-plane from the neutral axis, y_k - y_n, m."""
        return self.layer(name).offset - self.neutral_axis


@dataclass(frozen=True)
class BeamSegment:
    """A stretch of the beam between two consecutive breakpoints, with one section."""

    start: float
    """Start, m from the hub axis."""
    end: float
    """End, m from the hub axis."""
    films: tuple[str, ...]
    """The films that cover it (``"actuator"``, ``"sensor"``), whether or not they are stiff."""
    section: LayeredSection
    """Its section: the beam alone unless ``film_mechanics`` is on."""

    @property
    def length(self) -> float:
        """end - start, m."""
        return self.end - self.start

    @property
    def mass_per_length(self) -> float:
        """rho A of the section, kg/m."""
        return self.section.mass_per_length

    @property
    def bending_stiffness(self) -> float:
        """EI about the section's neutral axis, N m^2."""
        return self.section.bending_stiffness

    @property
    def axial_stiffness(self) -> float:
        """EA of the section, N."""
        return self.section.axial_stiffness

    @property
    def neutral_axis(self) -> float:
        """y_n of the section, m from the beam's mid-plane."""
        return self.section.neutral_axis


@dataclass(frozen=True)
class CouplingSegment:
    """A film's coupling coefficient over one stretch [start, end] of constant section."""

    start: float
    """Start, m from the hub axis."""
    end: float
    """End, m from the hub axis."""
    coefficient: float
    """Actuator: moment per volt, N m/V (about +z, +c at start and -c at end). Sensor:
    volts per radian of slope difference, V/rad (``v_oc += c (angle(end) - angle(start))``)."""


@dataclass(frozen=True)
class FilmCoupling:
    """How the films couple to the beam, for every model (FEM, reduced model, statics).

    ``actuator``: the equivalent loads of ``v_p`` are, on each segment, a pair of moments
    ``+c v_p`` about +z at its start and ``-c v_p`` at its end (G3 for one segment with
    ``c = face_sign c_a``). ``sensor``: ``v_oc = sum c (w'(end) - w'(start)) +
    sensor_feedthrough v_p`` (G4 for one segment with ``c = -face_sign s_c`` and no
    feedthrough). Empty tuples for a missing film (the bare-rig rule of RigSpec).
    """

    actuator: tuple[CouplingSegment, ...]
    sensor: tuple[CouplingSegment, ...]
    sensor_feedthrough: float
    """v_oc per volt of v_p through the actuated segments' extension, V/V (0 unless
    ``film_mechanics`` is on and the films overlap)."""

    def actuator_node_moments(self) -> tuple[tuple[float, float], ...]:
        """The actuator's point moments per volt, ((x in m, N m/V about +z), ...), by x.

        Adjacent segments' pairs add at the shared point; points whose moments cancel
        exactly are dropped. For G3: ``((start, face_sign c_a), (end, -face_sign c_a))``.
        """
        points: dict[float, float] = {}
        for seg in self.actuator:
            points[seg.start] = points.get(seg.start, 0.0) + seg.coefficient
            points[seg.end] = points.get(seg.end, 0.0) - seg.coefficient
        return tuple((x, m) for x, m in sorted(points.items()) if m != 0.0)


# ---------------------------------------------------------------------- primitives
def merge_breakpoints(points: Sequence[float], tip: float, tol: float) -> np.ndarray:
    """Sorted, distinct positions (m): points closer than ``tol`` merged, the last ``tip``."""
    ordered = sorted(points)
    out = [ordered[0]]
    for p in ordered[1:]:
        if p - out[-1] > tol:
            out.append(p)
    out[-1] = tip
    return np.array(out)


def merge_couplings(segments: Sequence[CouplingSegment]) -> tuple[CouplingSegment, ...]:
    """Join adjacent segments with equal coefficients (fewer loads and terms, same sums)."""
    out: list[CouplingSegment] = []
    for seg in segments:
        if out and out[-1].end == seg.start and out[-1].coefficient == seg.coefficient:
            out[-1] = CouplingSegment(out[-1].start, seg.end, seg.coefficient)
        else:
            out.append(seg)
    return tuple(out)


def segment_properties(
    segments: Sequence[BeamSegment], breakpoints: np.ndarray, node_x: np.ndarray, tol: float
) -> dict[str, np.ndarray]:
    """Section properties of each element of a mesh, from the segment it lies in.

    Parameters
    ----------
    segments : sequence of BeamSegment
        The beam's segments, in order.
    breakpoints : ndarray
        Their ends (where the section may change), m from the hub axis.
    node_x : array_like, shape (n_nodes,)
        Node positions from the hub axis, m, with a node at every breakpoint.
    tol : float
        How close a node must be to a breakpoint to be on it, m.

    Returns
    -------
    dict of ndarray, each shape (n_nodes - 1,)
        ``mass_per_length`` (kg/m), ``bending_stiffness`` (N m^2), ``axial_stiffness`` (N).

    Raises
    ------
    InputError
        If an element spans a breakpoint (then it has no single section).
    """
    x = np.asarray(node_x, dtype=float)
    starts = np.array([s.start for s in segments])
    for p in breakpoints:
        if np.min(np.abs(x - p)) > tol:
            raise InputError(
                f"node_x must have a node at every section breakpoint; none at {p!r} m"
            )
    mid = 0.5 * (x[:-1] + x[1:])
    index = np.clip(np.searchsorted(starts, mid, side="right") - 1, 0, len(segments) - 1)
    return {
        name: np.array([getattr(segments[i], name) for i in index])
        for name in ("mass_per_length", "bending_stiffness", "axial_stiffness")
    }
