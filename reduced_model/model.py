"""The paper's assumed-modes model of the flexible link, (20) to (34) and Appendix B.

Generalized coordinates ``q~ = [theta, q_1 .. q_N]`` (22); the beam deflection in the hub
frame is ``w(s, t) = sum_i phi_i(s) q_i(t)`` (8) with the clamped-free modes of
:mod:`reduced_model.modes` and ``s`` measured from the beam root. The kinetic energy

    T = 1/2 J_h theta'^2 + 1/2 int_0^L rho A ((r + s) theta' + w')^2 ds
        + 1/2 m_tip ((r + L) theta' + w'(L))^2

(``r`` the hub radius, ``m_tip`` a point payload) and the strain energy
``U = 1/2 EI int (w'')^2 ds`` give M and K; the errata of docs/modeling.md are applied:

* E1: the hub-mode coupling is ``M[0, i] = rho A int (r + s) phi_i ds`` (``coupling="exact"``,
  the default); ``coupling="paper"`` keeps the printed, dimensionally wrong
  ``rho A int phi_i ds`` so a study can show its effect.
* E2: ``H[i, i] = 2 zeta_i m_ii omega_i`` with omega_i the frequency of mode i itself.
* E3: ``B = [0_{(N+1) x 2}; M^-1 f_S]`` with ``f_S`` of shape (N+1, 2) (30).

With ``static_correction=True`` the truncated modes (N+1, N+2, ...) are kept as a
quasi-static (residual-flexibility, mode-acceleration) response: the outputs with a
static error (``tip_deflection``, ``v_oc``) get the exact static response of the beam to
each load minus what the N kept modes already give, from the closed form of
:mod:`reduced_model.statics`; the loads are the actuator's moment pair (v_p) and the
d'Alembert loads of the kept coordinates' accelerations (hub frame and tip mass). That
adds a feedthrough ``D`` from u and a term ``Delta C`` through the accelerations; the
dynamics (A, B, the frequencies) are unchanged. Derivation: docs/reduced_model.md.

With ``rig.film_mechanics`` (docs/modeling.md I6) the film-covered segments are layered
sections and the integrals of M and K are taken over them; the assumed modes are then the
stepped beam's own (``basis="own"``) or the uniform beam's as a Ritz basis
(``basis="uniform"``), see :class:`AssumedModesModel`.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import scipy.linalg

from fem_plant.errors import InputError, InputTypeError
from fem_plant.rig import RigSpec
from mpc.errors import ErrorFactory
from mpc.validation import check_integer, is_integer
from reduced_model.discrete import DiscreteModel, check_time_step, zoh_discretize, zoh_matrices
from reduced_model.modes import ClampedFreeModes, SteppedModes
from reduced_model.statics import COUPLINGS, STATIC_LOADS, STATIC_OUTPUTS, CantileverStatics

__all__ = ["MAX_MODES", "OUTPUT_UNITS", "AssumedModesModel", "check_modes"]

#: Outputs the model can produce (``output_matrix``), with their units.
OUTPUT_UNITS: dict[str, str] = {
    "v_theta": "V",
    "v_oc": "V",
    "theta": "rad",
    "theta_rate": "rad/s",
    "tip_deflection": "m",
    "tip_velocity": "m/s",
}

#: The most flexible modes a run's models may keep (``predictor.n_modes``,
#: ``process_modes``; the class itself takes any number, for convergence studies of the
#: modal series). Past it the model is no longer the beam: on the paper's beam mode 100's
#: half wavelength is 5.3 thicknesses, where Euler-Bernoulli theory (no shear, no rotary
#: inertia) already puts the frequency about 6 % high, and it lies 870 times above the
#: Nyquist frequency of Ts = 10 ms (a sampled loop sees such modes only as static
#: compliance: ``static_correction``). And a run's cost grows as the cube of the states:
#: building its MPC on 100 modes takes 0.8 s, 200 modes 3.3 s, 1000 modes minutes
#: (measured on the study path, issue 22 item 7; docs/reduced_model.md).
MAX_MODES = 100



def check_modes(name: str, value: Any, *, type_error: ErrorFactory | None = None) -> int:
    """A number of flexible modes, 1 to :data:`MAX_MODES`, as an int (InputError naming
    ``name`` and saying why past the bound)."""
    if is_integer(value) and value > MAX_MODES:
        raise InputError(
            f"{name}: must be at most {MAX_MODES} modes, got {value} (past it Euler-Bernoulli "
            "theory no longer describes the beam and the model costs the cube of its "
            "states; reduced_model.MAX_MODES, docs/reduced_model.md)"
        )
    return check_integer(name, value, minimum=1, type_error=type_error)


#: The damping models of the flexible modes (G7).
DAMPINGS = ("modal", "stiffness")
_BASES = ("own", "uniform")


class AssumedModesModel:
    """Linear assumed-modes model of hub and beam with the two piezo films.

    Parameters
    ----------
    rig : RigSpec
        The rig; every parameter comes from it.
    n_modes : int, default 4
        Number N of clamped-free modes kept, >= 1.
    coupling : {"exact", "paper"}, default "exact"
        Hub-mode coupling term of M (docs/modeling.md E1).
    damping : {"modal", "stiffness"}, default "modal"
        ``"modal"``: every mode gets ``rig.damping_ratio`` (the paper, (17)).
        ``"stiffness"``: stiffness-proportional damping ``H_qq = alpha K_qq`` with alpha
        set so the first clamped mode has ``rig.damping_ratio``; then
        ``zeta_i = zeta_1 omega_i / omega_1``, as in the finite-element plant (G7).
    static_correction : bool, default False
        Add the quasi-static response of the truncated modes (module docstring): exact
        static gains for ``v_oc`` and ``tip_deflection`` from any N, at the cost of a
        feedthrough ``D`` (and of ``u_prev`` states in :meth:`discretize`).
    basis : {"own", "uniform"}, default "own"
        The assumed modes when ``rig.film_mechanics`` makes the beam stepped (I6, Notes):
        ``"own"``, the layered beam's own clamped-free modes (exact clamped frequencies
        for any N); ``"uniform"``, the uniform beam's modes (13) as a Ritz basis (full M
        and K, slow convergence). No effect on a uniform beam.

    Notes
    -----
    With ``rig.film_mechanics`` (docs/modeling.md I6) the film-covered segments are
    layered sections: ``M_qq = int rho A(s) phi phi^T``, ``K_qq = int EI(s) phi'' phi''^T``,
    ``M[0, i] = int rho A(s) (r + s) phi_i``, ``M[0, 0]`` with the films' mass, each integral
    by Gauss-Legendre quadrature over the segments (``segment_integrals`` of the modes), and
    the films' coefficients of :meth:`RigSpec.film_coupling` (arms from each segment's
    neutral axis, and the sensor's feedthrough from ``v_p`` in ``D``).
    ``damping="modal"`` then damps the model's own clamped modes (``H_qq = M_qq Phi
    diag(2 zeta omega) Phi^T M_qq``, Phi mass-normalised). A model without film mechanics
    is the paper's, unchanged. A model for a rig with film mechanics that should not know
    them (a nominal predictor) is built from ``rig.replace(film_mechanics=False)``.

    Attributes
    ----------
    M, K, H : ndarray, shape (N+1, N+1)
        Mass (kg m^2, kg m, kg), stiffness and damping matrices of (23).
    F : ndarray, shape (N+1, n_u)
        Input matrix f_S of (30): columns for v_m (N m/V) and v_p, then one per array
        actuator of ``rig.actuators`` (docs/modeling.md C5); n_u = 2 for the paper's rig.
    C : ndarray, shape (2, n_states)
        Output matrix for y = [v_theta, v_oc], V: (34), plus ``Delta C`` when corrected.
    D : ndarray, shape (2, n_u)
        Feedthrough for y, V/V: zero without the static correction and without the
        sensor's feedthrough of film mechanics (I6).
    modes : ClampedFreeModes or SteppedModes
        The assumed modes (``SteppedModes`` for a layered beam with ``basis="own"``).
    """

    def __init__(
        self,
        rig: RigSpec,
        n_modes: int = 4,
        coupling: str = "exact",
        damping: str = "modal",
        static_correction: bool = False,
        basis: str = "own",
    ) -> None:
        if not isinstance(rig, RigSpec):
            raise InputTypeError(f"rig must be a RigSpec, got {type(rig).__name__}")
        check_integer("n_modes", n_modes, minimum=1)  # any number: series convergence
        if coupling not in COUPLINGS:
            raise InputError(f"coupling must be one of {COUPLINGS}, got {coupling!r}")
        if damping not in DAMPINGS:
            raise InputError(f"damping must be one of {DAMPINGS}, got {damping!r}")
        if basis not in _BASES:
            raise InputError(f"basis must be one of {_BASES}, got {basis!r}")
        if not isinstance(static_correction, bool | np.bool_):
            raise InputTypeError(
                f"static_correction must be True or False, got {static_correction!r}"
            )
        if static_correction and rig.actuators:
            raise InputError(
                "static_correction: not available on a rig with actuator arrays "
                f"(rig.actuators {[a.name for a in rig.actuators]}): the residual "
                "flexibility is derived for the paper's actuator film's load only (issue "
                "20); use static_correction = False"
            )
        self.rig = rig
        # M1: a voltage-driven motor with inductance adds its armature current as the last
        # state; any other motor is its first-order equivalent (RigSpec.first_order_hub).
        motor = rig.motor
        self._armature = motor if motor is not None and motor.has_current_state else None
        self.static_correction = bool(static_correction)
        self.n_modes = int(n_modes)
        self.coupling = coupling
        self.damping = damping
        self.basis = basis
        self._coupling = rig.film_coupling()
        bare = (rig.beam.bending_stiffness, rig.beam.mass_per_length)
        sections = rig.sections()
        layered = any((seg.bending_stiffness, seg.mass_per_length) != bare for seg in sections)
        self.modes: ClampedFreeModes | SteppedModes
        if layered and basis == "own":
            self.modes = SteppedModes(
                np.array([seg.length for seg in sections]),
                np.array([seg.bending_stiffness for seg in sections]),
                np.array([seg.mass_per_length for seg in sections]),
                self.n_modes,
            )
        else:
            self.modes = ClampedFreeModes(rig.beam.length, self.n_modes)
        self._layers = self._layered_matrices() if layered else None
        self.M = self._mass_matrix()
        self._check_mass_matrix()
        self.K = self._stiffness_matrix()
        self.H = self._damping_matrix()
        self.F = self._input_matrix()
        self._inertia_residual: dict[str, np.ndarray] = {}
        self._residual = self._residual_flexibility() if self.static_correction else None
        self.C, self.D = self.output_maps(("v_theta", "v_oc"))

    @property
    def input_names(self) -> tuple[str, ...]:
        """The inputs, in the order of u and of the columns of F, B and D (the rig's)."""
        return self.rig.input_names

    @property
    def output_names(self) -> tuple[str, ...]:
        """The rig's measured outputs (``v_theta``, ``v_oc``, then its sensors'), the
        default outputs of :meth:`discretize` for a plant or a controller of the rig."""
        return self.rig.output_names

    def __repr__(self) -> str:
        return (
            f"AssumedModesModel(n_modes={self.n_modes}, coupling={self.coupling!r}, "
            f"damping={self.damping!r}, static_correction={self.static_correction})"
        )

    @property
    def has_armature_state(self) -> bool:
        """Whether the armature current is a state (a voltage-driven motor with inductance,
        docs/modeling.md M1): then the last of :attr:`n_states`, ``armature_current`` (A)."""
        return self._armature is not None

    @property
    def n_states(self) -> int:
        """State dimension 2(N+1), plus 1 with the armature state (M1)."""
        return 2 * (self.n_modes + 1) + int(self.has_armature_state)

    @property
    def state_names(self) -> tuple[str, ...]:
        """Names of x = [theta, q_1..q_N, theta', q_1'..q_N'] (33), then
        ``armature_current`` with the armature state (M1)."""
        q = ["theta", *[f"q_{i}" for i in range(1, self.n_modes + 1)]]
        names = (*q, *[f"{name}_rate" for name in q])
        return (*names, "armature_current") if self.has_armature_state else names

    # ------------------------------------------------------------------ matrices
    def _local(self, positions: np.ndarray | float) -> np.ndarray:
        """Hub-axis positions (m) to distances from the beam root (m)."""
        return np.asarray(positions, dtype=float) - self.rig.hub.radius

    def _mass_matrix(self) -> np.ndarray:
        rig, modes = self.rig, self.modes
        rho_a, r, length = rig.beam.mass_per_length, rig.hub.radius, rig.beam.length
        n = self.n_modes
        m = np.zeros((n + 1, n + 1))
        m[0, 0] = rig.rigid_inertia  # with the films' mass under film mechanics (I6)
        tip = modes.tip()
        if self._layers is not None:  # layered film segments (I6): by quadrature
            key = "coupling" if self.coupling == "exact" else "coupling_paper"
            coupling, m_qq = self._layers[key], self._layers["mass"]
        else:
            uniform = self._uniform_modes()
            if self.coupling == "exact":
                coupling = rho_a * (r * uniform.integral + uniform.first_moment)  # E1
            else:
                coupling = rho_a * uniform.integral  # the printed term, kept for study (E1)
            m_qq = np.diag(rho_a * uniform.norm)
        # The tip body: its mass at the tip, w(L) = sum phi_i(L) q_i, and its rotary
        # inertia turning with the tip slope, angle theta + sum phi_i'(L) q_i (T =
        # J_t (theta' + phi'(L) q')^2 / 2; J_t itself is in rigid_inertia).
        slope = self._tip_slope()
        coupling = coupling + rig.tip_mass * (r + length) * tip + rig.tip_inertia * slope
        m[0, 1:] = coupling
        m[1:, 0] = coupling
        m[1:, 1:] = m_qq + rig.tip_mass * np.outer(tip, tip) + rig.tip_inertia * np.outer(
            slope, slope
        )
        return m

    def _tip_slope(self) -> np.ndarray:
        """``phi_i'(L)``, 1/m, shape (n_modes,)."""
        return self.modes.shapes(self.modes.length, derivative=1)[0]

    def _check_mass_matrix(self) -> None:
        """M must be positive definite (kinetic energy); the printed coupling can break it.

        The printed term of E1 has the units of a mass where a mass times a length belongs:
        with many modes ``sum_i M[0, i]^2 / M[i, i]`` tends to the beam's mass (Parseval),
        which exceeds ``M[0, 0]`` (kg m^2) when the beam's mass in kg is larger than the
        rig's inertia in kg m^2 (the paper's rig with film mechanics, N >= 8).
        """
        try:
            np.linalg.cholesky(self.M)
        except np.linalg.LinAlgError:
            if self.coupling == "paper":
                raise InputError(
                    f"coupling: 'paper' (the printed hub-mode coupling of E1) makes M "
                    f"indefinite for this rig with n_modes = {self.n_modes}: its term rho A "
                    "int phi_i has the units of mass, not mass times length, and the modes' "
                    "couplings add up to more than M[0, 0] = "
                    f"{float(self.M[0, 0]):.6g} kg m^2; use fewer modes or coupling='exact'"
                ) from None
            raise InputError(  # pragma: no cover - the exact M is a Gram matrix
                f"rig: the mass matrix of this rig and n_modes = {self.n_modes} is not positive "
                "definite"
            ) from None

    def _stiffness_matrix(self) -> np.ndarray:
        k = np.zeros((self.n_modes + 1, self.n_modes + 1))
        if self._layers is not None:  # layered film segments (I6): by quadrature
            k[1:, 1:] = self._layers["stiffness"]
        else:
            curvature = self._uniform_modes().curvature_norm
            k[1:, 1:] = np.diag(self.rig.beam.bending_stiffness * curvature)
        return k

    def _uniform_modes(self) -> ClampedFreeModes:
        """The modes of a uniform beam (no layered segments): the closed-form cantilever
        modes, whose integrals are closed forms too."""
        if not isinstance(self.modes, ClampedFreeModes):  # pragma: no cover - by construction
            raise TypeError("the closed-form integrals need the uniform beam's modes")
        return self.modes

    def _layered_matrices(self) -> dict[str, np.ndarray]:
        """M_qq, K_qq and the hub coupling of a beam with layered film segments (I6).

        Sums over the segments of ``rho A_k int phi phi^T``, ``EI_k int phi'' phi''^T`` and
        ``rho A_k int (r + s) phi`` (``int phi`` for the printed coupling of E1), each by
        Gauss-Legendre quadrature on the segment (the modes are smooth within one).
        """
        rig, modes = self.rig, self.modes
        r = rig.hub.radius
        n = self.n_modes
        out = {
            "mass": np.zeros((n, n)),
            "stiffness": np.zeros((n, n)),
            "coupling": np.zeros(n),
            "coupling_paper": np.zeros(n),
        }
        for seg in rig.sections():
            part = modes.segment_integrals(*self._local(np.array([seg.start, seg.end])))
            out["mass"] += seg.mass_per_length * part["mass"]
            out["stiffness"] += seg.bending_stiffness * part["curvature"]
            out["coupling"] += seg.mass_per_length * (r * part["integral"] + part["first_moment"])
            out["coupling_paper"] += seg.mass_per_length * part["integral"]
        # Symmetric to rounding by construction; make it exact.
        out["mass"] = 0.5 * (out["mass"] + out["mass"].T)
        out["stiffness"] = 0.5 * (out["stiffness"] + out["stiffness"].T)
        return out

    def _damping_matrix(self) -> np.ndarray:
        h = np.zeros_like(self.K)
        # M1: B_m, plus a first-order motor's back-EMF damping (with the armature state the
        # EMF acts through the circuit instead).
        hub = self.rig.hub if self.has_armature_state else self.rig.first_order_hub
        h[0, 0] = hub.friction
        zeta = self.rig.damping_ratio
        k_qq = self.K[1:, 1:]
        if self.damping == "modal" and self._layers is not None:
            # The Ritz modes are not the layered beam's: damp its own clamped modes (I6).
            w2, phi = scipy.linalg.eigh(k_qq, self.M[1:, 1:])  # phi^T M_qq phi = I
            m_phi = self.M[1:, 1:] @ phi
            h_qq = m_phi @ np.diag(2.0 * zeta * np.sqrt(w2)) @ m_phi.T
            h[1:, 1:] = 0.5 * (h_qq + h_qq.T)
        elif self.damping == "modal":
            m_ii = np.diag(self.M)[1:]
            k_ii = np.diag(k_qq)
            omega_i = np.sqrt(k_ii / m_ii)  # = (15) without a tip mass (E2)
            h[1:, 1:] = np.diag(2.0 * zeta * m_ii * omega_i)
        else:
            omega_1 = self.natural_frequencies(hub="clamped")[0]
            h[1:, 1:] = (2.0 * zeta / omega_1) * k_qq  # G7
        return h

    def _input_matrix(self) -> np.ndarray:
        rig = self.rig
        f = np.zeros((self.n_modes + 1, len(rig.input_names)))
        # k_u (a motor's derived one, M1); 0 with the armature state: v_m drives the circuit,
        # whose current acts on the hub (:meth:`_dynamics`).
        if not self.has_armature_state:
            f[0, 0] = float(rig.first_order_hub.torque_constant or 0.0)
        # (28) with G3: f_i = -sgn(z_c) c_a (phi_i'(r_e) - phi_i'(r_s)), c = sgn(z_c) c_a;
        # with film mechanics one such pair per actuator section (I6). Without an actuator
        # v_p has no effect (bare-rig rule): no segments.
        for seg in self._coupling.actuator:
            slopes = self.modes.shapes(self._local(np.array([seg.start, seg.end])), derivative=1)
            f[1:, 1] += -seg.coefficient * (slopes[1] - slopes[0])
        # The array actuators (issue 20 item 5): the same G3 pair, one column each.
        for j, segments in enumerate(rig.actuator_couplings(), start=2):
            for seg in segments:
                x = self._local(np.array([seg.start, seg.end]))
                slopes = self.modes.shapes(x, derivative=1)
                f[1:, j] += -seg.coefficient * (slopes[1] - slopes[0])
        return f

    # ------------------------------------------------------------------ static correction
    def _modal_deflection(self, load: str) -> np.ndarray:
        """The N kept modes' static coordinates q per unit load (hub frame held), (N,)."""
        g = {
            "v_p": self.F[1:, 1],
            "hub_acceleration": -self.M[1:, 0],
            "tip_force": self.modes.tip(),
        }[load]
        if self._layers is None:
            return g / np.diag(self.K)[1:]  # K_qq diagonal: the modes are K-orthogonal
        return np.linalg.solve(self.K[1:, 1:], g)  # layered films: a Ritz basis (I6)

    def _modal_static(self, outputs: Sequence[str], load: str) -> np.ndarray:
        """The N kept modes' static outputs per unit load (hub frame held), shape (n,):
        names of :data:`~reduced_model.statics.STATIC_OUTPUTS` or of a sensor of
        ``rig.sensors`` that reads the beam's bending (:meth:`_bending_row`)."""
        q = self._modal_deflection(load)
        rows = {"tip_deflection": self.modes.tip(), "v_oc": self.sensor_coefficients}
        sensors = self._sensor_map_by_name()
        y = np.array(
            [(rows[n] if n in rows else self._bending_row(sensors[n])) @ q for n in outputs]
        )
        if load == "v_p" and self._coupling.sensor_feedthrough != 0.0:
            # The sensor's reading of the actuator's extension (I6) is the model's own.
            y = y + np.array([self._feedthrough(name)[1] for name in outputs])
        return y

    def _feedthrough(self, name: str) -> np.ndarray:
        """The direct term of output ``name`` from u = [v_m, v_p] without the correction.

        Only ``v_oc`` has one: the sensor's reading of the actuator's extension with film
        mechanics (I6), V/V; zeros otherwise.
        """
        out = np.zeros(len(self.rig.input_names))
        if name == "v_oc":
            out[1] = self._coupling.sensor_feedthrough
        return out

    def _kept_inertia_residual(self, exact: CantileverStatics, name: str) -> np.ndarray:
        """Residual response of output ``name`` per unit q_k'' of each kept mode, shape (N,).

        The d'Alembert load of a kept mode's acceleration is ``-rho A(s) phi_k(s)``. On the
        uniform beam it has no truncated part (the modes are mass orthogonal and exact
        eigenfunctions); on a layered beam (I6) the Ritz modes are neither, and the
        residual ``exact(-rho A phi_k) - c^T K_qq^-1 Phi^T(-rho A phi_k)`` is not zero:
        ``exact`` by quadrature of the influence function
        (:meth:`CantileverStatics.point_force_influence`) over each segment.
        """
        modes, r = self.modes, self.rig.hub.radius
        exact_response = np.zeros(self.n_modes)
        for seg in self.rig.sections():
            nodes, weights = modes.gauss_points(seg.start - r, seg.end - r)
            influence = exact.point_force_influence((name,), nodes)[0]
            load = seg.mass_per_length * modes.shapes(nodes)  # (n_nodes, N), per unit q''
            exact_response -= (weights * influence) @ load
        tip, slope = modes.tip(), self._tip_slope()
        distributed_mass = (
            self.M[1:, 1:]
            - self.rig.tip_mass * np.outer(tip, tip)
            - self.rig.tip_inertia * np.outer(slope, slope)
        )
        rows = {"tip_deflection": tip, "v_oc": self.sensor_coefficients}
        modal = -(rows[name] @ np.linalg.solve(self.K[1:, 1:], distributed_mass))
        return exact_response - modal

    def _residual_flexibility(self) -> dict[str, np.ndarray]:
        """Residual (exact minus kept-mode) static response per output with a static error.

        Returns, per name of :data:`~reduced_model.statics.STATIC_OUTPUTS`, the residual
        per unit of each load of :data:`~reduced_model.statics.STATIC_LOADS`, shape (3,).
        The exact response uses the hub-acceleration load the model's coupling implies
        (E1), so the correction completes the truncation and nothing else.
        """
        exact = CantileverStatics(self.rig, coupling=self.coupling)
        out = {}
        # a sensor of the arrays that reads the bending (a gauge, a tip position sensor, a
        # film) has the same truncation error as tip_deflection and v_oc (issue 20)
        for sensor, smap in zip(self.rig.sensors, self.rig.sensor_maps(), strict=True):
            if smap.tip_deflection != 0.0 or smap.slopes:
                out[sensor.name] = np.array(
                    [
                        exact.sensor_response(smap, load)
                        - self._modal_static((sensor.name,), load)[0]
                        for load in STATIC_LOADS
                    ]
                )
        for name in STATIC_OUTPUTS:
            out[name] = np.array(
                [
                    exact.response((name,), load)[0] - self._modal_static((name,), load)[0]
                    for load in STATIC_LOADS
                ]
            )
            if self._layers is not None:  # I6: the Ritz modes' own inertia has a residual
                self._inertia_residual[name] = self._kept_inertia_residual(exact, name)
        return out

    def _correction_rows(self, outputs: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
        """``Delta C`` (len, 2(N+1)) and ``D`` (len, 2) of the static correction.

        The truncated modes respond quasi-statically to the loads that act on them: the
        actuator's moment pair (v_p) and the d'Alembert loads of the kept coordinates'
        accelerations, ``-rho A (r + s) theta''`` and, at the tip mass, ``-m_tip ((r + L)
        theta'' + sum_k phi_k(L) q_k'')``; the distributed inertia of the kept modes has no
        truncated part (mass orthogonality; with film mechanics it has, I6:
        :meth:`_kept_inertia_residual`). The accelerations are the model's own,
        ``q~'' = A_acc x + B_acc u`` (the lower rows of the state equation).
        """
        n1 = self.n_modes + 1
        delta_c = np.zeros((len(outputs), self.n_states))
        d = np.zeros((len(outputs), len(self.rig.input_names)))
        if self._residual is None:
            return delta_c, d
        a, b = self._dynamics()
        a_acc, b_acc = a[n1 : 2 * n1], b[n1 : 2 * n1]
        tip = self.modes.tip()
        for i, name in enumerate(outputs):
            if name not in self._residual:
                continue  # no static error: v_theta, theta and the velocities
            r_p, r_a, r_t = self._residual[name]
            acc_row = np.concatenate([[r_a], -self.rig.tip_mass * r_t * tip])
            if name in self._inertia_residual:  # layered films (I6)
                acc_row[1:] += self._inertia_residual[name]
            delta_c[i] = acc_row @ a_acc
            d[i] = acc_row @ b_acc
            d[i, 1] += r_p
        return delta_c, d

    @property
    def sensor_coefficients(self) -> np.ndarray:
        """Q_i of (26) with G4: V per unit q_i, shape (N,); zeros without a sensor."""
        out = np.zeros(self.n_modes)
        # G4: -face_sign s_c (phi'(end) - phi'(start)); per sensor section with film
        # mechanics (I6). No segments without a sensor (zeros).
        for seg in self._coupling.sensor:
            slopes = self.modes.shapes(self._local(np.array([seg.start, seg.end])), derivative=1)
            out += seg.coefficient * (slopes[1] - slopes[0])
        return out

    def output_maps(
        self, outputs: Sequence[str] = ("v_theta", "v_oc")
    ) -> tuple[np.ndarray, np.ndarray]:
        """The model's outputs ``y = C x + D u``, static correction included when enabled.

        Parameters
        ----------
        outputs : sequence of str
            Names from :data:`OUTPUT_UNITS`.

        Returns
        -------
        C : ndarray, shape (len(outputs), n_states)
            :meth:`output_matrix` plus ``Delta C`` of the correction.
        D : ndarray, shape (len(outputs), n_u)
            Feedthrough from u = [v_m, v_p, ...] (V); an accelerometer's direct term
            (docs/modeling.md C5); otherwise zero without the correction and for the
            outputs without a static error (``v_theta``, ``theta``, the velocities: a
            velocity's quasi-static part would need du/dt, which a model cannot give),
            except ``v_oc``'s reading of the actuator's extension with film mechanics
            (I6), which the model has with or without the correction.
        """
        c = self.output_matrix(outputs)
        delta_c, d = self._correction_rows(outputs)
        if self._coupling.sensor_feedthrough != 0.0:
            d = d + np.array([self._feedthrough(name) for name in outputs]).reshape(d.shape)
        sensors = self._sensor_map_by_name()
        for i, name in enumerate(outputs):
            if name in sensors:  # an accelerometer's direct term (issue 20 item 4)
                d[i] += self._sensor_rows(sensors[name])[1]
        return c + delta_c, d

    def _sensor_map_by_name(self) -> dict[str, Any]:
        return dict(zip((x.name for x in self.rig.sensors), self.rig.sensor_maps(), strict=True))

    def _bending_row(self, smap: Any) -> np.ndarray:
        """The row on the flexible coordinates q (N,) of a sensor map's bending terms: its
        ``tip_deflection`` on ``phi_i(L)``, each slope difference on ``phi_i'(end) -
        phi_i'(start)`` (G4's form); not its hub angle or tip acceleration."""
        row = smap.tip_deflection * self.modes.tip()
        for seg in smap.slopes:
            slopes = self.modes.shapes(self._local(np.array([seg.start, seg.end])), derivative=1)
            row = row + seg.coefficient * (slopes[1] - slopes[0])
        return np.asarray(row, dtype=float)

    def _sensor_rows(self, smap: Any) -> tuple[np.ndarray, np.ndarray]:
        """C row (n_states,) and D row (n_u,) of one sensor of the rig's arrays (issue 20).

        The :class:`~fem_plant.rig.SensorMap` on the modes: ``hub_angle`` on theta,
        ``tip_deflection`` on ``phi_i(L)``, each slope difference on ``phi_i'(end) -
        phi_i'(start)`` (G4's form), and ``tip_acceleration`` on ``(r + L) theta'' + sum
        phi_i(L) q_i''`` with the accelerations the model's own, ``q~'' = A_acc x + B_acc
        u`` (the lower rows of the state equation): a D row, since the accelerations
        respond at once to the inputs.
        """
        n1 = self.n_modes + 1
        row = np.zeros(self.n_states)  # an armature current (M1) reads nothing
        d = np.zeros(len(self.rig.input_names))
        tip = self.modes.tip()
        row[0] += smap.hub_angle
        row[1:n1] += self._bending_row(smap)
        if smap.tip_acceleration != 0.0:
            arm = self.rig.hub.radius + self.rig.beam.length
            acc = smap.tip_acceleration * np.concatenate([[arm], tip])
            a, b = self._dynamics()
            row += acc @ a[n1 : 2 * n1]
            d += acc @ b[n1 : 2 * n1]
        return row, d

    @property
    def static_outputs(self) -> tuple[str, ...]:
        """The outputs with a static response (:meth:`static_response`), which the static
        correction completes: ``tip_deflection``, ``v_oc`` and each sensor of
        ``rig.sensors`` that reads the bending (a strain gauge, a tip position sensor, a
        film); not the hub angle, the velocities or an accelerometer."""
        sensors = self._sensor_map_by_name()
        bending = (n for n, m in sensors.items() if m.tip_deflection != 0.0 or m.slopes)
        return (*STATIC_OUTPUTS, *bending)

    @property
    def has_feedthrough(self) -> bool:
        """Whether ``y = C x + D u`` has ``D != 0``: with the static correction, or with the
        sensor's feedthrough of film mechanics (I6). :meth:`discretize` then carries
        ``u_prev``."""
        accelerometer = any(m.tip_acceleration != 0.0 for m in self.rig.sensor_maps())
        return (
            self.static_correction or self._coupling.sensor_feedthrough != 0.0 or accelerometer
        )

    def static_response(
        self, outputs: Sequence[str] = STATIC_OUTPUTS, load: str = "v_p"
    ) -> np.ndarray:
        """The model's static outputs per unit load with the hub frame held, shape (n,).

        The kept modes' static deflection plus, when ``static_correction`` is on, the
        residual of the truncated ones (then equal to the closed form of
        :class:`~reduced_model.statics.CantileverStatics` by construction).

        Parameters
        ----------
        outputs : sequence of str
            Names from :data:`~reduced_model.statics.STATIC_OUTPUTS`, or of a sensor of
            ``rig.sensors`` that reads the bending (a strain gauge, a tip position sensor
            without its hub-angle part, a film; docs/rigs.md).
        load : {"v_p", "hub_acceleration", "tip_force"}
            Per V, per rad/s^2 of hub acceleration (the quasi-static response of the
            flexible coordinates relative to the accelerating hub frame: the free hub's
            inertia relief), per N at the tip.
        """
        if isinstance(outputs, str):
            raise InputTypeError("outputs must be a sequence of names, not a single string")
        if load not in STATIC_LOADS:
            raise InputError(f"load must be one of {list(STATIC_LOADS)}, got {load!r}")
        for name in outputs:
            if name not in self.static_outputs:
                raise InputError(
                    f"outputs: {name!r} has no static response; expected names from "
                    f"{list(self.static_outputs)}"
                )
        y = self._modal_static(outputs, load)
        if self._residual is not None:
            k = list(STATIC_LOADS).index(load)
            y = y + np.array([self._residual[name][k] for name in outputs])
        return y

    def output_matrix(self, outputs: Sequence[str] = ("v_theta", "v_oc")) -> np.ndarray:
        """Modal rows mapping the state to named outputs ((34) and its analogues).

        These are the kept modes' rows only; with the static correction the model's
        outputs are :meth:`output_maps` (``C x + D u``).

        Parameters
        ----------
        outputs : sequence of str
            Names from :data:`OUTPUT_UNITS`: ``v_theta`` (V, encoder k_theta*theta),
            ``v_oc`` (V, sensor (25)), ``theta`` (rad), ``theta_rate`` (rad/s),
            ``tip_deflection`` (m, w(L) in the hub frame), ``tip_velocity`` (m/s); or
            the name of a sensor of ``rig.sensors`` (its :class:`~fem_plant.rig.
            SensorMap`, docs/modeling.md C5; an accelerometer's row here is its C part,
            its D row is in :meth:`output_maps`).

        Returns
        -------
        ndarray, shape (len(outputs), n_states)
        """
        if isinstance(outputs, str):
            raise InputTypeError("outputs must be a sequence of names, not a single string")
        n1 = self.n_modes + 1
        rows = []
        sensors = self._sensor_map_by_name()
        for name in outputs:
            row = np.zeros(self.n_states)
            if name == "v_theta":
                row[0] = self.rig.hub.encoder_gain
            elif name == "v_oc":
                row[1:n1] = self.sensor_coefficients
            elif name == "theta":
                row[0] = 1.0
            elif name == "theta_rate":
                row[n1] = 1.0
            elif name == "tip_deflection":
                row[1:n1] = self.modes.tip()
            elif name == "tip_velocity":
                row[n1 + 1 : 2 * n1] = self.modes.tip()
            elif name in sensors:
                row = self._sensor_rows(sensors[name])[0]
            else:
                raise InputError(
                    f"outputs: unknown output {name!r}; expected names from "
                    f"{[*OUTPUT_UNITS, *sensors]}"
                )
            rows.append(row)
        return np.array(rows).reshape(len(rows), self.n_states)

    # ------------------------------------------------------------------ analysis
    def natural_frequencies(self, hub: str = "free") -> np.ndarray:
        """Undamped flexible-mode frequencies, rad/s, ascending.

        Parameters
        ----------
        hub : {"free", "clamped"}
            ``"free"``: the whole system (23) with the hub free to turn; its rigid-body
            mode (frequency 0) is excluded. ``"clamped"``: theta fixed, the cantilever
            (Table I's boundary condition, E5).

        Returns
        -------
        ndarray, shape (N,)
        """
        if hub == "free":
            eig = scipy.linalg.eigh(self.K, self.M, eigvals_only=True)
            eig = np.sort(eig)[1:]  # drop the rigid mode (K has exactly one zero eigenvalue)
        elif hub == "clamped":
            eig = scipy.linalg.eigh(self.K[1:, 1:], self.M[1:, 1:], eigvals_only=True)
        else:
            raise InputError(f"hub must be 'free' or 'clamped', got {hub!r}")
        return np.sqrt(np.sort(eig))

    def state_space(
        self, outputs: Sequence[str] = ("v_theta", "v_oc")
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Continuous state space (31)-(34) with the errata E3 applied.

        Parameters
        ----------
        outputs : sequence of str
            Output names (see :meth:`output_matrix`); default y = [v_theta, v_oc].

        Returns
        -------
        A : ndarray, shape (n_states, n_states), 1/s
        B : ndarray, shape (n_states, 2)
            Inputs u = [v_m, v_p], V.
        C : ndarray, shape (len(outputs), n_states)
        D : ndarray, shape (len(outputs), 2)
            Zeros, except with the static correction (:meth:`output_maps`).
        """
        a, b = self._dynamics()
        c, d = self.output_maps(outputs)
        return a, b, c, d

    def _dynamics(self) -> tuple[np.ndarray, np.ndarray]:
        """A and B of (32) with E3, and the armature circuit with its state (M1).

        With the armature state ``i`` (last): the hub's row of ``M q~''`` gets the torque
        ``eta_g eta_m N k_t i``, and ``L di/dt = K_a v_m - R i - k_b N theta'``.
        """
        n1 = self.n_modes + 1
        n = self.n_states
        m_inv_k = np.linalg.solve(self.M, self.K)
        m_inv_h = np.linalg.solve(self.M, self.H)
        a = np.zeros((n, n))
        a[:n1, n1 : 2 * n1] = np.eye(n1)
        a[n1 : 2 * n1, :n1] = -m_inv_k
        a[n1 : 2 * n1, n1 : 2 * n1] = -m_inv_h
        b = np.zeros((n, self.F.shape[1]))
        b[n1 : 2 * n1, :] = np.linalg.solve(self.M, self.F)  # E3
        motor = self._armature
        if motor is not None:
            hub_torque = np.zeros(n1)
            hub_torque[0] = motor.torque_per_ampere  # N m/A on theta's row
            a[n1 : 2 * n1, -1] = np.linalg.solve(self.M, hub_torque)
            a[-1, n1] = -motor.back_emf_per_hub_rate / motor.inductance
            a[-1, -1] = -motor.resistance / motor.inductance
            b[-1, 0] = motor.amplifier_gain / motor.inductance
        return a, b

    def discretize(self, Ts: float, outputs: Sequence[str] | None = None) -> DiscreteModel:
        """Exact zero-order-hold discretization with sample time ``Ts`` (s).

        ``outputs`` (names of :meth:`output_matrix`) default to the rig's measured outputs,
        :attr:`output_names`: ``("v_theta", "v_oc")`` on the paper's rig, then the sensors
        of ``rig.sensors`` (issue 20).

        Without a feedthrough (:attr:`has_feedthrough`: no static correction, no film
        mechanics' sensor feedthrough): ``x[k+1] = A x[k] + B u[k]``, ``y[k] = C x[k]``.

        With one, the continuous output ``y = C x + D u`` has a feedthrough, which the
        sampled loop sees one sample late (C3): ``y_k`` is read at ``t_k``, before ``u_k``
        acts, while ``u_{k-1}`` is still held, so ``y_k = C x_k + D u_{k-1}``. The state
        then carries the previous input, ``z_k = [x_k, u_{k-1}]``::

            z[k+1] = [[Ad, 0], [0, 0]] z[k] + [[Bd], [I]] u[k]
            y[k]   = [C, D] z[k]                                (D_z = 0)

        so a controller that needs ``D = 0`` (``mpc.LinearMPC``) takes it unchanged; its
        two extra states are named ``v_m_prev`` and ``v_p_prev`` (V), and a plant
        simulated with the continuous model (:class:`~reduced_model.LinearPlant`) reads
        ``C x + D u`` with ``u`` the input held over the step just ended: the same.

        Returns
        -------
        DiscreteModel
            ``x[k+1] = A x[k] + B u[k]``, ``y[k] = C x[k]`` (``D`` zero in both cases).
        """
        outputs = self.output_names if outputs is None else outputs
        a, b, c, d = self.state_space(outputs)
        names = {"input_names": self.rig.input_names, "output_names": tuple(outputs)}
        if not self.has_feedthrough:
            return zoh_discretize(a, b, c, d, Ts, state_names=self.state_names, **names)
        ts = check_time_step("Ts", Ts)
        ad, bd = zoh_matrices(a, b, ts)
        n, n_u = b.shape
        az = np.zeros((n + n_u, n + n_u))
        az[:n, :n] = ad
        bz = np.vstack([bd, np.eye(n_u)])
        cz = np.hstack([c, d])
        return DiscreteModel(
            az,
            bz,
            cz,
            np.zeros_like(d),
            ts,
            state_names=(*self.state_names, *(f"{u}_prev" for u in self.rig.input_names)),
            **names,
        )

    def static_deflection(self, v_p: float) -> np.ndarray:
        """Modal coordinates q (shape (N,)) of the clamped-hub static response to v_p (V).

        The kept modes only; the truncated ones' part is in :meth:`static_response`.
        """
        return np.linalg.solve(self.K[1:, 1:], self.F[1:, 1] * v_p)
