"""Exact static response of the rig's beam clamped to the hub frame, in closed form.

This is the reference the static (residual-flexibility) correction of
:class:`~reduced_model.AssumedModesModel` is built from, and the closed form its tests
compare with. It solves the beam's static equilibrium directly, without modes:

* the beam is an Euler-Bernoulli cantilever of length ``L`` clamped at the root
  (``s = 0``, at the hub radius ``r``; ``s`` runs along the beam from the root), its
  deflection ``w(s)`` measured in the hub frame (C1);
* a load case gives the bending curvature ``kappa(s) = w''(s)`` in closed form (below);
* every output with a static error is an integral of the curvature, because
  ``w(0) = w'(0) = 0``:

      tip deflection  w(L)             = int_0^L (L - s) kappa(s) ds
      sensor voltage  v_oc             = -face_sign s_c int_a^b kappa(s) ds   (G4)

  (``a``, ``b`` the sensor film's ends, ``s_c`` its volts per radian).

Load cases, each per unit of its amplitude:

``"v_p"`` (per V)
    The G3 moment pair of the actuator: ``EI kappa = -face_sign c_a`` on the film,
    ``0`` elsewhere (the pair is self-equilibrated, so the clamp carries no moment).
``"hub_acceleration"`` (per rad/s^2)
    The d'Alembert load of a rigidly accelerating hub frame, the inertia relief of the
    free hub: a distributed load ``p(s) = -rho A (r + s)`` (``-rho A`` for the printed
    coupling of E1, which implies a uniform load) and a tip force ``-m_tip (r + L)``.
``"tip_force"`` (per N)
    A transverse force at the tip, positive along +w (the tip mass's inertia load).

For a distributed load ``p`` and a tip force ``P`` the bending moment is
``M(s) = int_s^L p(x) (x - s) dx + P (L - s)`` and ``kappa = M / EI``; the load
polynomials are integrated exactly (numpy polynomials), so the result is exact to
rounding. A missing film contributes nothing (the bare-rig rule of RigSpec).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.polynomial import Polynomial

from fem_plant.errors import InputError, InputTypeError
from fem_plant.rig import RigSpec, SensorMap

__all__ = ["STATIC_LOADS", "STATIC_OUTPUTS", "CantileverStatics"]

#: Load cases of :meth:`CantileverStatics.response`, with the unit of their amplitude.
STATIC_LOADS: dict[str, str] = {"v_p": "V", "hub_acceleration": "rad/s^2", "tip_force": "N"}
#: Outputs with a static response (every other output of the model has none).
STATIC_OUTPUTS: tuple[str, ...] = ("tip_deflection", "v_oc")

#: The hub-mode couplings of M (E1): the exact one and the printed one.
COUPLINGS = ("exact", "paper")


class CantileverStatics:
    """Closed-form static outputs of the clamped beam (hub frame) under unit loads.

    Parameters
    ----------
    rig : RigSpec
        Beam, hub radius, films and tip mass.
    coupling : {"exact", "paper"}, default "exact"
        Which hub-acceleration load to use: the physical ``-rho A (r + s)`` (E1, exact) or
        the uniform ``-rho A`` that the printed coupling term implies.
    """

    def __init__(self, rig: RigSpec, coupling: str = "exact") -> None:
        if not isinstance(rig, RigSpec):
            raise InputTypeError(f"rig must be a RigSpec, got {type(rig).__name__}")
        if coupling not in COUPLINGS:
            raise InputError(f"coupling must be one of {COUPLINGS}, got {coupling!r}")
        self.rig = rig
        self.coupling = coupling

    # ------------------------------------------------------------------ curvature
    def _curvature(self, load: str) -> list[tuple[float, float, Polynomial]]:
        """Curvature kappa(s) per unit load as pieces (s_from, s_to, polynomial in s), 1/m."""
        if self.rig.film_mechanics:
            return self._layered_curvature(load)
        rig = self.rig
        beam, r, length = rig.beam, rig.hub.radius, rig.beam.length
        ei = beam.bending_stiffness
        if load == "v_p":
            act = rig.actuator
            if act is None:
                return []
            kappa = -act.face_sign * rig.actuator_moment_per_volt / ei
            return [(act.start - r, act.end - r, Polynomial([kappa]))]
        if load == "hub_acceleration":
            rho_a = beam.mass_per_length
            # Distributed d'Alembert load of the accelerating frame and the tip mass's.
            p = (
                Polynomial([-rho_a * r, -rho_a])
                if self.coupling == "exact"
                else Polynomial([-rho_a])
            )
            tip = -rig.tip_mass * (r + length)
        elif load == "tip_force":
            p, tip = Polynomial([0.0]), 1.0
        else:
            raise InputError(f"load must be one of {list(STATIC_LOADS)}, got {load!r}")
        s = Polynomial([0.0, 1.0])
        first = (p * s).integ()  # antiderivatives of x p(x) and p(x)
        zeroth = p.integ()
        moment = (first(length) - first) - s * (zeroth(length) - zeroth) + tip * (length - s)
        return [(0.0, length, moment / ei)]

    def _pieces(self) -> list[tuple[float, float, float, float]]:
        """The beam's segments as (s_from, s_to, EI, rho A), s from the root (m)."""
        r = self.rig.hub.radius
        return [
            (seg.start - r, seg.end - r, seg.bending_stiffness, seg.mass_per_length)
            for seg in self.rig.sections()
        ]

    def _layered_curvature(self, load: str) -> list[tuple[float, float, Polynomial]]:
        """:meth:`_curvature` for a stepped beam (layered film segments, I6): piecewise EI
        and rho A; the bending moment of a statically determinate cantilever is still
        ``M(s) = int_s^L p(x) (x - s) dx + P (L - s)``, now with a piecewise load."""
        rig = self.rig
        r, length = rig.hub.radius, rig.beam.length
        pieces = self._pieces()
        if load == "v_p":
            # Each actuator segment's G3 pair gives EI_k kappa = -c_k on it (I6).
            out = []
            for seg in rig.film_coupling().actuator:
                a, b = seg.start - r, seg.end - r
                for lo, hi, ei, _ in pieces:
                    if min(hi, b) > max(lo, a):
                        out.append((max(lo, a), min(hi, b), Polynomial([-seg.coefficient / ei])))
            return out
        if load == "hub_acceleration":
            def p_of(rho_a: float) -> Polynomial:
                if self.coupling == "exact":
                    return Polynomial([-rho_a * r, -rho_a])
                return Polynomial([-rho_a])

            tip = -rig.tip_mass * (r + length)
        elif load == "tip_force":
            def p_of(rho_a: float) -> Polynomial:
                return Polynomial([0.0])

            tip = 1.0
        else:
            raise InputError(f"load must be one of {list(STATIC_LOADS)}, got {load!r}")
        s = Polynomial([0.0, 1.0])
        loads = [(lo, hi, p_of(rho_a)) for lo, hi, _, rho_a in pieces]
        out = []
        for j, (lo, hi, ei, _) in enumerate(pieces):
            first = (loads[j][2] * s).integ()  # antiderivatives of x p_j(x) and p_j(x)
            zeroth = loads[j][2].integ()
            moment = (first(hi) - first) - s * (zeroth(hi) - zeroth) + tip * (length - s)
            for a, b, p in loads[j + 1 :]:  # the load beyond this segment
                moment = moment + _integral(p * s, a, b) - s * _integral(p, a, b)
            out.append((lo, hi, moment / ei))
        return out

    # ------------------------------------------------------------------ outputs
    def response(self, outputs: Sequence[str] = STATIC_OUTPUTS, load: str = "v_p") -> np.ndarray:
        """Static outputs per unit load.

        Parameters
        ----------
        outputs : sequence of str
            Names from :data:`STATIC_OUTPUTS`: ``tip_deflection`` (m per unit load) and
            ``v_oc`` (V per unit load).
        load : str
            A key of :data:`STATIC_LOADS`.

        Returns
        -------
        ndarray, shape (len(outputs),)
        """
        if isinstance(outputs, str):
            raise InputTypeError("outputs must be a sequence of names, not a single string")
        pieces = self._curvature(load)
        rig = self.rig
        length, r = rig.beam.length, rig.hub.radius
        out = []
        for name in outputs:
            if name == "tip_deflection":
                weight = Polynomial([length, -1.0])  # (L - s)
                out.append(sum(_integral(k * weight, a, b) for a, b, k in pieces))
            elif name == "v_oc":
                if rig.sensor is None:
                    out.append(0.0)
                    continue
                # G4 per sensor segment (one without film mechanics), and the actuator's
                # extension read by the sensor where they overlap (I6).
                coupling = rig.film_coupling()
                v_oc = 0.0
                for seg in coupling.sensor:
                    lo, hi = seg.start - r, seg.end - r
                    slope_difference = sum(
                        _integral(k, max(a, lo), min(b, hi))
                        for a, b, k in pieces
                        if min(b, hi) > max(a, lo)
                    )
                    v_oc += seg.coefficient * slope_difference
                if load == "v_p":
                    v_oc += coupling.sensor_feedthrough
                out.append(v_oc)
            else:
                raise InputError(
                    f"outputs: {name!r} has no static response; expected names from "
                    f"{list(STATIC_OUTPUTS)}"
                )
        return np.array(out, dtype=float)

    def slope_difference(self, start: float, end: float, load: str = "v_p") -> float:
        """``w'(end) - w'(start)`` per unit load, rad: the curvature's integral over the
        span, positions ``start <= end`` in m from the hub axis (as a film's or a gauge's
        ends, :class:`~fem_plant.rig.CouplingSegment`)."""
        r = self.rig.hub.radius
        lo, hi = start - r, end - r
        return sum(
            (_integral(k, max(a, lo), min(b, hi)) for a, b, k in self._curvature(load)
             if min(b, hi) > max(a, lo)),
            0.0,
        )  # fmt: skip

    def sensor_response(self, smap: SensorMap, load: str = "v_p") -> float:
        """The static reading of a sensor of ``rig.sensors`` per unit load (hub frame held),
        in the sensor's unit: its map's ``tip_deflection`` times ``w(L)`` and each slope
        difference's coefficient times :meth:`slope_difference` (docs/rigs.md, "What each
        sensor reads"); its hub angle and tip acceleration read nothing at rest."""
        value = smap.tip_deflection * self.response(("tip_deflection",), load)[0]
        for seg in smap.slopes:
            value += seg.coefficient * self.slope_difference(seg.start, seg.end, load)
        return float(value)

    def point_force_influence(
        self, outputs: Sequence[str], s: np.ndarray | float
    ) -> np.ndarray:
        """Bending outputs per unit transverse force at ``s`` (m from the root), per N.

        The influence functions of the clamped (stepped) beam: for a force at ``s`` the
        moment is ``s - x`` on ``x < s`` and ``kappa = (s - x) / EI(x)``, so

            tip(s)  = int_0^s (L - x)(s - x) / EI(x) dx,
            v_oc(s) = sum_k c_k int_{a_k}^{min(b_k, s)} (s - x) / EI(x) dx

        (``c_k`` the sensor's coefficients, :meth:`RigSpec.film_coupling`), piecewise
        polynomials in ``s``, evaluated exactly. The static response to a distributed
        transverse load ``p`` is ``int p(s) influence(s) ds`` (the reduced model's static
        correction uses it for the kept modes' inertia on a layered beam, I6). The
        sensor's feedthrough from ``v_p`` is not a bending output and is not included.

        Returns
        -------
        ndarray, shape (len(outputs), n)
        """
        if isinstance(outputs, str):
            raise InputTypeError("outputs must be a sequence of names, not a single string")
        s_arr = np.atleast_1d(np.asarray(s, dtype=float))
        rig = self.rig
        r, length = rig.hub.radius, rig.beam.length
        pieces = self._pieces()
        out = np.zeros((len(outputs), s_arr.size))
        for i, name in enumerate(outputs):
            if name == "tip_deflection":
                for lo, hi, ei, _ in pieces:
                    up = np.clip(s_arr, lo, hi)  # integrate over [lo, min(hi, s)]

                    def anti(x: np.ndarray) -> np.ndarray:
                        return length * s_arr * x - (length + s_arr) * x**2 / 2.0 + x**3 / 3.0

                    out[i] += (anti(up) - anti(np.full_like(s_arr, lo))) / ei
            elif name == "v_oc":
                for seg in rig.film_coupling().sensor:
                    a, b = seg.start - r, seg.end - r
                    for lo, hi, ei, _ in pieces:
                        lo2, hi2 = max(lo, a), min(hi, b)
                        if hi2 <= lo2:
                            continue
                        up = np.clip(s_arr, lo2, hi2)
                        value = s_arr * (up - lo2) - (up**2 - lo2**2) / 2.0
                        out[i] += seg.coefficient * value / ei
            else:
                raise InputError(
                    f"outputs: {name!r} has no static response; expected names from "
                    f"{list(STATIC_OUTPUTS)}"
                )
        return out

    def deflection(self, s: np.ndarray | float, load: str = "v_p") -> np.ndarray:
        """Static deflection w(s) per unit load, m, at distances ``s`` (m) from the root.

        Parameters
        ----------
        s : array_like, shape (n,) or scalar
            Positions along the beam from the root, m, in [0, L].
        load : str
            A key of :data:`STATIC_LOADS`.

        Returns
        -------
        ndarray, shape (n,)
            ``w(s) = int_0^s (s - x) kappa(x) dx``.
        """
        s_arr = np.atleast_1d(np.asarray(s, dtype=float))
        length = self.rig.beam.length
        if (
            s_arr.ndim != 1
            or np.any(~np.isfinite(s_arr))
            or np.any(s_arr < 0)
            or np.any(s_arr > length * (1 + 1e-12))
        ):
            raise InputError(f"s must lie in [0, L = {length}] m, got {s!r}")
        pieces = self._curvature(load)
        out = np.zeros_like(s_arr)
        for i, si in enumerate(s_arr):
            weight = Polynomial([si, -1.0])  # (s - x)
            out[i] = sum(
                _integral(k * weight, a, min(b, si)) for a, b, k in pieces if min(b, si) > a
            )
        return out


def _integral(poly: Polynomial, a: float, b: float) -> float:
    """Exact integral of a polynomial over [a, b]."""
    anti = poly.integ()
    return float(anti(b) - anti(a))
