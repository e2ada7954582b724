"""Grey-box identification of a rig's uncertain physical parameters from its tests.

``python -m studies identify data.csv --rig datasheet.toml --out identified.toml``: from a
measurement file (:mod:`studies.measurement`) and the data-sheet rig, estimate the
parameters a user does not know well (:data:`PARAMETERS`: the beam's modulus, the damping
ratio, the hub's inertia and friction, the motor's torque constant, each film's d31, the
outputs' offsets), the rest fixed from the rig file, and write the identified rig and a
report beside it (docs/identification.md). The outputs are those the rig has: ``v_theta``,
``v_oc`` and the sensors of its ``[[sensors]]`` (each in its unit, their gains from the rig
file); a rig with ``[[actuators]]`` is refused by name.

The model (:class:`GreyBoxModel`): the assumed-modes model (docs/reduced_model.md) of the
rig with the candidate parameters, with the loop's known imperfections in it: the
amplifiers' first-order lag (docs/modeling.md I3; the slew limit is left out), the
sensor's input high-pass (I7), the computational delay (I1, the exact ZOH with a
fractional delay) and the sampling convention of C3 (``y_k = C x_k + D u_{k-1}``),
simulated from rest at the data's sample time with the recorded commands (ZOH).

The estimator (:func:`identify`): output error, maximum likelihood for white Gaussian
measurement noise of unknown variance per output (quantization counted as noise, I2):
``scipy.optimize.least_squares`` on residuals whitened by each output's noise level,
re-estimated from the residuals until it settles (the concentrated likelihood's
stationary point). Positive parameters in log scale (a film's d31 by its magnitude, its
sign kept), the offsets in V. Started from the data sheet, the modulus and the hub's
inertia first from the data's two lowest spectral peaks (an output-error fit of a
lightly damped mode over many periods has local minima a period apart), then fitted over
growing windows of each test (1 s, 2.5 s, all). Confidence intervals from the Fisher
information ``J^T J`` of the whitened residuals, scaled by their variance; a parameter
the data do not determine (relative standard error above :data:`UNDETERMINED`, or in the
null space of J) is named in an :class:`IdentificationError`.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.optimize

from fem_plant.errors import InputError, RunError
from fem_plant.rig import INPUT_NAMES, RigSpec
from reduced_model.discrete import zoh_matrices
from studies.measurement import Measurement, optional_signals, rig_signals

__all__ = [
    "CORRELATED",
    "PARAMETERS",
    "UNDETERMINED",
    "UNEXPLAINED",
    "GreyBoxModel",
    "IdentificationError",
    "IdentificationResult",
    "Parameter",
    "damped_modes",
    "fem_free_modes",
    "film_sensor_parameter",
    "identified_rig",
    "identify",
    "noise_floor",
]

#: A parameter whose relative standard error (of its log) exceeds this is not determined
#: by the data: its 95 % interval spans more than a factor e^(2 * 1.96 * 0.5) = 7.1.
UNDETERMINED = 0.5
#: A fit whose residual RMS exceeds this many times the data's own noise level
#: (:func:`noise_floor`) is reported as not explaining the data (a warning).
UNEXPLAINED = 3.0
#: Pairs of parameters whose estimates correlate beyond this are reported (a warning): the
#: data determine mainly a combination of the two (their intervals stay valid).
CORRELATED = 0.999


class IdentificationError(RunError):
    """The fit did not converge, or the data do not determine some parameters (named)."""


@dataclass(frozen=True)
class Parameter:
    """One identifiable parameter.

    Attributes
    ----------
    name : str
        Dotted rig field (``"hub.inertia"``) or ``"offset.<output>"``.
    label, unit : str
        For the report.
    log : bool
        Fitted as the log of its magnitude (positive parameters; a d31 keeps its sign).
    """

    name: str
    label: str
    unit: str
    log: bool = True


#: Every parameter :func:`identify` can fit, by name (those of a film only on a rig that
#: has it, ``offset.<output>`` for each output fitted).
PARAMETERS: dict[str, Parameter] = {
    p.name: p
    for p in (
        Parameter("beam.youngs_modulus", "beam Young's modulus E", "Pa"),
        Parameter("damping_ratio", "damping ratio zeta_1 (first clamped mode, G7)", ""),
        Parameter("hub.inertia", "hub inertia J_h", "kg m^2"),
        Parameter("hub.friction", "hub viscous friction B_m", "N m s/rad"),
        Parameter("hub.torque_constant", "motor torque constant k_u", "N m/V"),
        Parameter("actuator.d31", "actuator film d31", "C/N"),
        Parameter("sensor.d31", "sensor film d31", "C/N"),
    )
}


def _offset(name: str, unit: str = "V") -> Parameter:
    return Parameter(f"offset.{name}", f"offset of {name}", unit, log=False)


#: The d31 of a film of the sensor array (issue 20's ``[[sensors]]``, type
#: ``piezo_film``): ``"sensors.<name>.d31"`` (:func:`film_sensor_parameter`).
_ARRAY_FILM = "sensors."


def film_sensor_parameter(name: str) -> Parameter:
    """The fitted d31 of the sensor array's film ``name`` (its output), C/N."""
    return Parameter(f"{_ARRAY_FILM}{name}.d31", f"film {name} d31", "C/N")


def _array_film(rig: RigSpec, name: str) -> Any:
    """The array sensor of ``"sensors.<name>.d31"`` (a piezo film of rig.sensors)."""
    sensor_name = name[len(_ARRAY_FILM) : -len(".d31")]
    for sensor in rig.sensors:
        if sensor.name == sensor_name and sensor.kind == "piezo_film":
            return sensor
    films = [x.name for x in rig.sensors if x.kind == "piezo_film"]
    raise InputError(
        f"parameters: {name!r}: the rig has no film {sensor_name!r} in its sensor array "
        f"(its films: {films})"
    )


def rig_value(rig: RigSpec, name: str) -> float:
    """The rig's value of a dotted parameter name (``"hub.inertia"``,
    ``"sensors.v_oc2.d31"``)."""
    if name.startswith(_ARRAY_FILM):
        return float(_array_film(rig, name).film.d31)
    obj: Any = rig
    for part in name.split("."):
        obj = getattr(obj, part)
    return float(obj)


def with_values(rig: RigSpec, values: dict[str, float]) -> RigSpec:
    """The rig with the rig fields of ``values`` (dotted names) changed (offsets ignored)."""
    changes: dict[str, Any] = {}
    sensors = list(rig.sensors)
    for name, value in values.items():
        head, _, tail = name.partition(".")
        if head == "offset":
            continue
        if name.startswith(_ARRAY_FILM):  # a film of the sensor array: its d31
            old = _array_film(rig, name)
            new = dataclasses.replace(old, film=dataclasses.replace(old.film, d31=float(value)))
            sensors[sensors.index(old)] = new
            changes["sensors"] = sensors
            continue
        if tail:
            changes.setdefault(head, {})[tail] = float(value)
        else:
            changes[head] = float(value)
    return rig.replace(**changes)


class GreyBoxModel:
    """The rig's sampled model as the data see it (module docstring).

    Parameters
    ----------
    rig : RigSpec
        The rig (its amplifier time constants and the sensor's input resistance are used).
    Ts : float
        Sample time, s.
    outputs : sequence of str
        Outputs to simulate (names of ``AssumedModesModel.output_maps``).
    delay : float, default 0
        The loop's delay, s, in [0, Ts] (I1).
    n_modes : int, default 4
    damping : {"stiffness", "modal"}, default "stiffness"
        The damping model (G7): ``"stiffness"`` is the FEM truth's.
    static_correction : bool, default True
        The truncated modes' static part (S1): exact static gains of ``v_oc`` and of the
        sensors of ``rig.sensors`` that read the bending (a gauge, a tip position sensor, a
        film).
    lagged_feedthrough : bool, default True
        With stiffness-proportional damping, pass the static correction's feedthrough ``D``
        through the first-order lag ``1 / (1 + alpha s)``, ``alpha = 2 zeta_1 / omega_1``
        (G7; Notes). No effect with modal damping or without the correction.

    Notes
    -----
    Why the lag: a truncated mode ``i`` far above the band obeys ``m_i q'' + alpha k_i q' +
    k_i q = f_i`` with stiffness-proportional damping; its inertia negligible, it is the
    Kelvin-Voigt element ``alpha q' + q = f_i / k_i``, a lag of time constant ``alpha``, the
    same for every such mode (6.2 ms with zeta_1 = 0.03 on the paper's beam: not small
    against Ts = 10 ms). The static correction assumes them instantaneous. Measured on the
    FEM truth (E -20 %, zeta_1 = 0.03, J_h +40 %, exact parameters, no noise): the RMS
    error of ``v_oc`` over the 200 V actuator test is 1.23e-5 V with the instantaneous
    correction and (see docs/identification.md) less with the lag.
    """

    def __init__(
        self,
        rig: RigSpec,
        Ts: float,
        outputs: Sequence[str],
        *,
        delay: float = 0.0,
        n_modes: int = 4,
        damping: str = "stiffness",
        static_correction: bool = True,
        lagged_feedthrough: bool = True,
    ) -> None:
        from reduced_model import AssumedModesModel

        if not 0.0 <= delay <= Ts:
            raise InputError(f"delay: must be in [0, Ts = {Ts:g}] s, got {delay!r}")
        model = AssumedModesModel(
            rig, n_modes, damping=damping, static_correction=static_correction
        )
        self.model = model
        self.outputs = tuple(outputs)
        a, b, c, d = model.state_space(self.outputs)
        n, n_u = b.shape
        taus = rig.amplifier.time_constants
        lagged = [i for i in range(n_u) if taus[i] > 0.0]
        # applied input u_a = P c + Q a: the command where there is no lag, else the lag state
        p_mat = np.diag([0.0 if i in lagged else 1.0 for i in range(n_u)])
        q_mat = np.zeros((n_u, len(lagged)))
        for j, i in enumerate(lagged):
            q_mat[i, j] = 1.0
        tau_s = math.inf
        if rig.has_sensor and "v_oc" in self.outputs:
            tau_s = rig.sensor.input_resistance * rig.sensor.capacitance  # type: ignore[union-attr]
        n_z = 1 if math.isfinite(tau_s) else 0
        n_l = len(lagged)
        size = n + n_l + n_z
        # G7: the truncated modes' Kelvin-Voigt lag on the feedthrough (Notes)
        alpha = 0.0
        # only the correction's feedthrough (the rows of the outputs it completes): an
        # accelerometer's D, the kept modes' accelerations (issue 20), is instantaneous
        corrected = [static_correction and name in model.static_outputs for name in outputs]
        d_lag = np.where(np.array(corrected, dtype=bool)[:, None], d, 0.0)
        if lagged_feedthrough and damping == "stiffness" and np.any(d_lag):
            alpha = 2.0 * rig.damping_ratio / model.natural_frequencies("clamped")[0]
        n_r = n_u if alpha > 0.0 else 0
        size += n_r
        a_aug = np.zeros((size, size))
        b_aug = np.zeros((size, n_u))
        a_aug[:n, :n] = a
        a_aug[:n, n : n + n_l] = b @ q_mat
        b_aug[:n] = b @ p_mat
        for j, i in enumerate(lagged):  # I3: a' = (c - a) / tau, the slew below
            a_aug[n + j, n + j] = -1.0 / taus[i]
            b_aug[n + j, i] = 1.0 / taus[i]
        slews = rig.amplifier.slew_rates
        self._slew = [(n + j, i, float(taus[i]), float(slews[i])) for j, i in enumerate(lagged)
                      if math.isfinite(slews[i])]  # fmt: skip
        c_aug = np.zeros((len(self.outputs), size))
        c_aug[:, :n] = c
        if n_r:  # r' = (u_a - r) / alpha, y = C x + D r
            r0 = n + n_l
            a_aug[r0 : r0 + n_r, r0 : r0 + n_r] = -np.eye(n_r) / alpha
            a_aug[r0 : r0 + n_r, n : n + n_l] = q_mat / alpha
            b_aug[r0 : r0 + n_r] = p_mat / alpha
            c_aug[:, r0 : r0 + n_r] = d_lag
            d = d - d_lag
        c_aug[:, n : n + n_l] = d @ q_mat
        d_aug = d @ p_mat
        if n_z:  # I7: m = v_oc - z, z' = (v_oc - z) / (R C_c)
            k = self.outputs.index("v_oc")
            a_aug[-1, :] = c_aug[k] / tau_s
            a_aug[-1, -1] = -1.0 / tau_s
            b_aug[-1] = d_aug[k] / tau_s
            c_aug[k, -1] = -1.0
        # I1: x_{k+1} = Ad x_k + G0 u_k + G1 u_{k-1} (the exact ZOH with a fractional delay)
        ad1, g0 = zoh_matrices(a_aug, b_aug, Ts - delay)
        if delay > 0.0:
            ad2, gd = zoh_matrices(a_aug, b_aug, delay)
            self.Ad, self.G1 = ad1 @ ad2, ad1 @ gd
        else:
            self.Ad, self.G1 = ad1, np.zeros_like(g0)
        self.G0 = g0
        self._switch = ad1  # e^{A (Ts - delay)}: from the switching instant to t_{k+1}
        self.C, self.D = c_aug, d_aug
        self.Ts = float(Ts)
        self.n_inputs = n_u

    def simulate(self, u: np.ndarray) -> np.ndarray:
        """Outputs at the samples from rest under the commands ``u`` (shape (K, 2), V).

        Returns
        -------
        ndarray, shape (K, len(outputs))
            ``y_k = C x_k + D u_{k-1}`` (C3), V.
        """
        u = np.asarray(u, dtype=float)
        k_total = u.shape[0]
        u_prev = np.vstack([np.zeros((1, u.shape[1])), u[:-1]])
        forcing = u @ self.G0.T + u_prev @ self.G1.T  # (K, n)
        for state, i, tau, rate in self._slew:
            jump = self._slew_jump(u[:, i] - u_prev[:, i], tau, rate)
            forcing += np.outer(jump, self._switch[:, state])
        x = np.zeros(self.Ad.shape[0])
        states = np.empty((k_total, x.size))
        ad = self.Ad
        for k in range(k_total):
            states[k] = x
            x = ad @ x + forcing[k]
        return states @ self.C.T + u_prev @ self.D.T

    @staticmethod
    def _slew_jump(step: np.ndarray, tau: float, rate: float) -> np.ndarray:
        """The jump of the lag state that stands for a slew phase (I3), V, per command step.

        From a settled amplifier a command step ``e`` with ``|e| > S tau`` ramps at ``S``
        for ``t_s = (|e| - S tau) / S`` and then lags: its output falls short of the
        command by the area ``|e| t_s - S t_s^2 / 2 + S tau^2``, where the model's lag
        alone falls short by ``|e| tau``. The difference, as a jump of ``-difference / tau``
        of the lag state at the switching instant, gives the plant the same input area
        (exact to first order in ``t_s + tau``, which is short against the modes: 0.4 ms for
        a 200 V step of the typical piezo driver, I3).
        """
        size = np.abs(step)
        t_s = np.maximum(size - rate * tau, 0.0) / rate
        short = size * t_s - rate * t_s**2 / 2 + np.minimum(size, rate * tau) * tau
        extra = np.where(size > rate * tau, short - size * tau, 0.0)
        return -np.sign(step) * extra / tau

    def frequency_response(self, omega: np.ndarray) -> np.ndarray:
        """The sampled model's response at ``omega`` (rad/s), shape (n_omega, n_y, 2):
        ``C (z I - Ad)^-1 (G0 + G1 / z) + D / z`` at ``z = e^{j omega Ts}``."""
        out = np.empty((len(omega), self.C.shape[0], self.n_inputs), dtype=complex)
        eye = np.eye(self.Ad.shape[0])
        for i, w in enumerate(omega):
            z = np.exp(1j * w * self.Ts)
            out[i] = self.C @ np.linalg.solve(z * eye - self.Ad, self.G0 + self.G1 / z)
            out[i] += self.D / z
        return out


@dataclass
class IdentificationResult:
    """What :func:`identify` found.

    Attributes
    ----------
    rig : RigSpec
        The identified rig (the data sheet with the fitted fields).
    datasheet : RigSpec
        The rig it started from.
    parameters : list of Parameter
        The fitted parameters, in order.
    values, initial : ndarray
        Fitted and data-sheet values (offsets: 0), in each parameter's unit.
    lower, upper : ndarray
        95 % confidence interval (Fisher information), each parameter's unit.
    std_log : ndarray
        Standard error of each parameter's log (relative), or of the value itself for an
        offset, in V.
    correlation : ndarray, shape (p, p)
        Correlation of the estimates.
    singular_values : ndarray
        Of the whitened Jacobian in the fitted coordinates.
    residual_rms, noise : dict[str, float]
        Per output, in its unit (V; counts for an encoder): the fit's residual RMS and the
        noise level used for whitening.
    outputs : tuple of str
    settings : dict
        Model and estimator settings (n_modes, damping, static_correction, delay, Ts, ...).
    warnings : list of str
        Correlated pairs and the like.
    n_evaluations : int
    """

    rig: RigSpec
    datasheet: RigSpec
    parameters: list[Parameter]
    values: np.ndarray
    initial: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    std_log: np.ndarray
    correlation: np.ndarray
    singular_values: np.ndarray
    residual_rms: dict[str, float]
    noise: dict[str, float]
    outputs: tuple[str, ...]
    settings: dict[str, Any]
    warnings: list[str] = field(default_factory=list)
    n_evaluations: int = 0

    def value(self, name: str) -> float:
        """The fitted value of a parameter by name."""
        return float(self.values[[p.name for p in self.parameters].index(name)])

    def interval(self, name: str) -> tuple[float, float]:
        """The 95 % interval of a parameter by name."""
        i = [p.name for p in self.parameters].index(name)
        return float(self.lower[i]), float(self.upper[i])

    def model(self, rig: RigSpec | None = None) -> GreyBoxModel:
        """The grey-box model of ``rig`` (default the identified one) with the fit's
        settings."""
        s = self.settings
        return GreyBoxModel(
            self.rig if rig is None else rig,
            s["Ts"],
            self.outputs,
            delay=s["delay"],
            n_modes=s["n_modes"],
            damping=s["damping"],
            static_correction=s["static_correction"],
        )


def noise_floor(y: np.ndarray) -> np.ndarray:
    """Each column's white-noise level estimated without a model, V: the median absolute
    third difference, ``1.4826 median|d^3 y| / sqrt(20)`` (``var(d^3 n) = 20 sigma^2`` for
    white noise; the median ignores the transients, where the signal's own third
    difference dominates). An upper estimate where the signal is never quiet."""
    d3 = np.diff(np.asarray(y, dtype=float), n=3, axis=0)
    return np.maximum(1.4826 * np.median(np.abs(d3), axis=0) / math.sqrt(20.0), 1e-300)


def damped_modes(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Natural frequencies (rad/s) and damping ratios of the oscillatory modes of
    ``x' = a x``, by increasing frequency: ``omega_n = |lambda|``,
    ``zeta = -Re(lambda) / |lambda|`` of each eigenvalue with a positive imaginary part."""
    lam = np.linalg.eigvals(a)
    lam = lam[lam.imag > 1e-9 * np.maximum(np.abs(lam), 1.0)]
    lam = lam[np.argsort(np.abs(lam))]
    return np.abs(lam), -lam.real / np.abs(lam)


def fem_free_modes(rig: RigSpec, n_elements: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The FEM truth's free-hub modes (:func:`damped_modes` of its linearization at rest)."""
    from fem_plant import FemPlant

    plant = FemPlant(rig) if n_elements is None else FemPlant(rig, n_elements)
    lin = plant.linearized(hub="free")
    n = lin.M.shape[0]
    a = np.zeros((2 * n, 2 * n))
    a[:n, n:] = np.eye(n)
    a[n:, :n] = -np.linalg.solve(lin.M, lin.K)
    a[n:, n:] = -np.linalg.solve(lin.M, lin.D)
    return damped_modes(a)


def default_parameters(rig: RigSpec, outputs: Sequence[str]) -> list[str]:
    """The parameters fitted by default: :data:`PARAMETERS` the rig has (a film's d31
    only with that film; friction only when the data sheet gives a positive one, since it
    is fitted in log scale) and an offset per output, except an encoder in counts: an
    incremental count is zero where the record starts, at rest, as the model's hub angle
    (``offset.<encoder>`` may still be asked for). A bridge's imbalance, an
    accelerometer's bias, a position sensor's mounting and a film's input offset are
    physical offsets, fitted."""
    names = []
    for name in PARAMETERS:
        if name == "actuator.d31" and not rig.has_actuator:
            continue
        if name == "sensor.d31" and not (rig.has_sensor and "v_oc" in outputs):
            continue
        if name == "hub.friction" and rig.hub.friction <= 0.0:
            continue
        names.append(name)
    # each film of the sensor array read in the data: its d31, as the paper sensor's
    films = [
        film_sensor_parameter(x.name).name
        for x in rig.sensors
        if x.kind == "piezo_film" and x.name in outputs
    ]
    counted = {x.name for x in rig.sensors if x.kind == "encoder"}
    return [*names, *films, *(f"offset.{o}" for o in outputs if o not in counted)]


def identify(
    data: Measurement,
    rig: RigSpec,
    *,
    parameters: Sequence[str] | None = None,
    fixed: Sequence[str] = (),
    delay: float | None = None,
    n_modes: int = 4,
    damping: str = "stiffness",
    static_correction: bool = True,
    max_rounds: int = 4,
) -> IdentificationResult:
    """Fit the rig's uncertain parameters to a measurement (module docstring).

    Parameters
    ----------
    data : Measurement
        The record (:func:`~studies.measurement.read_measurement`): the commands of the
        rig's inputs (V) and the outputs it has (V; a sensor of ``rig.sensors`` in its own
        unit, counts for an encoder), each predicted by the model and whitened by its own
        noise level. The sensors' own gains (a bridge's gain and gauge factor, an
        accelerometer's sensitivity, an array film's d31) are the rig file's, not fitted.
        A record of a rig with an encoder in counts may lack ``v_theta``
        (:func:`~studies.measurement.optional_signals`): the fit then reads the hub angle
        by the counts alone.
    rig : RigSpec
        The data sheet: the starting point, and every parameter not fitted; its
        ``[[sensors]]`` are outputs of the fit, its ``[[actuators]]`` are refused (named).
        A rig with a
        ``[motor]`` is fitted, and written, as its first-order equivalent
        (:meth:`~fem_plant.rig.RigSpec.first_order`: ``hub.torque_constant`` the derived
        k_u, ``hub.friction`` with the back-EMF damping, ``hub.inertia`` with the rotor).
    parameters : sequence of str, optional
        Which to fit (names of :data:`PARAMETERS` and ``offset.<output>``); default
        :func:`default_parameters`.
    fixed : sequence of str
        Parameters to leave at the data sheet's value (removed from ``parameters``).
    delay : float, optional
        The loop's delay, s; default the file's ``delay`` note, else 0.
    n_modes, damping, static_correction
        The model (:class:`GreyBoxModel`).
    max_rounds : int, default 4
        Noise re-estimation rounds of the final fit.

    Returns
    -------
    IdentificationResult

    Raises
    ------
    InputError
        An unknown parameter, a parameter the rig does not have, a bad delay, array
        actuators: before any fit.
    IdentificationError
        The fit did not converge, or some parameters are not determined by the data (named,
        with what would determine them).
    """
    from studies.measurement import note_number

    # A rig with a motor is identified as its first-order equivalent (M1): k_u, B and J_h
    # with the rotor are what the data determine and what the designs read; the motor's
    # own data (R, k_t, the gear) cannot be told apart from them by these tests.
    rig = rig.first_order()
    if rig.actuators:  # the model's inputs are the paper's two (issue 20's arrays: not yet)
        raise InputError(
            f"rig.actuators: identify drives the paper's inputs (v_m, v_p) only; this rig's "
            f"array actuators {[a.name for a in rig.actuators]} are not in its model yet: "
            "give the data sheet without its [[actuators]] and record the tests with them at "
            "0 V (their columns are then ignored)"
        )
    inputs, outputs = rig_signals(rig)
    optional = optional_signals(rig)  # v_theta beside an encoder in counts
    outputs = tuple(n for n in outputs if n in data.signals or n not in optional)
    missing = [n for n in (*inputs, *outputs) if n not in data.signals]
    if missing:
        raise InputError(f"data: missing signal(s) {missing} of the rig")
    ts = data.Ts
    tau = note_number(data, "delay", 0.0) if delay is None else float(delay)
    if not (math.isfinite(tau) and 0.0 <= tau <= ts):
        raise InputError(f"delay: must be in [0, Ts = {ts:g}] s, got {tau!r}")
    chosen = list(default_parameters(rig, outputs) if parameters is None else parameters)
    for name in fixed:
        if name not in chosen:
            raise InputError(f"fixed: {name!r} is not among the fitted parameters {chosen}")
    chosen = [n for n in chosen if n not in fixed]
    params: list[Parameter] = []
    for name in chosen:
        if name.startswith("offset."):
            if name[7:] not in outputs:
                raise InputError(f"parameters: {name!r}: the rig's outputs are {list(outputs)}")
            params.append(_offset(name[7:], rig.output_units.get(name[7:], "V")))
            continue
        if name.startswith(_ARRAY_FILM) and name.endswith(".d31"):
            _array_film(rig, name)  # names the film if the rig has none of that name
            params.append(film_sensor_parameter(name[len(_ARRAY_FILM) : -len(".d31")]))
            continue
        if name not in PARAMETERS:
            raise InputError(
                f"parameters: unknown {name!r}; expected some of "
                f"{[*PARAMETERS, *(f'offset.{o}' for o in outputs)]}"
            )
        if name.startswith("actuator.") and not rig.has_actuator:
            raise InputError(f"parameters: {name!r}: the rig has no actuator")
        if name.startswith("sensor.") and not rig.has_sensor:
            raise InputError(f"parameters: {name!r}: the rig has no sensor")
        if name == "hub.friction" and rig.hub.friction <= 0.0:
            raise InputError(
                "parameters: 'hub.friction' is fitted in log scale and the data sheet gives 0; "
                "give a positive estimate in the rig file or fix it"
            )
        params.append(PARAMETERS[name])
    if not params:
        raise InputError("parameters: nothing to fit")
    u = np.zeros((data.time.size, len(INPUT_NAMES)))
    for j, name in enumerate(INPUT_NAMES):
        if name in data.signals:
            u[:, j] = data.signals[name]
    y = data.array(outputs)
    settings = {
        "Ts": ts,
        "delay": tau,
        "n_modes": int(n_modes),
        "damping": damping,
        "static_correction": bool(static_correction),
    }
    fit = _Fit(rig, params, u, y, outputs, settings)
    x0 = fit.start()
    fit.count = 0
    fit.sigma = np.maximum(np.std(y, axis=0), 1e-12)
    dead = fit.unexcited(x0)
    if dead:
        raise IdentificationError(
            f"the data do not determine {dead}: the model's outputs do not depend on them "
            "over this record (an input that stays constant, an output that is missing); "
            "fix them at the data sheet (--fix NAME), or record a test that excites them "
            "(python -m studies experiment: the motor pulse for the hub and the motor, the "
            "actuator step for the films)"
        )
    x = x0
    segments = data.segments() or [("record", float(data.time[0]), float(data.time[-1]) + ts)]
    starts = [s for _, s, _ in segments]
    # Growing windows: an output-error fit of a lightly damped mode over many periods has
    # local minima a period apart; a short window has one basin a half period wide.
    for window in (1.0, 2.5):
        mask = np.zeros(data.time.size, dtype=bool)
        for s in starts:
            mask |= (data.time >= s) & (data.time < s + window)
        if mask.all():
            break
        fit.sigma = fit.noise_levels(x, mask)
        x = fit.solve(x, mask).x
    mask = np.ones(data.time.size, dtype=bool)
    sol = None
    for _ in range(max_rounds):
        fit.sigma = fit.noise_levels(x, mask)
        sol = fit.solve(x, mask)
        x = sol.x
        change = np.max(np.abs(fit.noise_levels(x, mask) / fit.sigma - 1.0))
        if change < 0.02:
            break
    if sol is None or sol.status <= 0:
        raise IdentificationError(
            f"the fit did not converge ({getattr(sol, 'message', 'no rounds')}) after "
            f"{fit.count} model evaluations; last values: {fit.describe(x)}"
        )
    return fit.result(x, sol, mask)


class _Fit:
    """The least-squares problem of :func:`identify` in the fitted coordinates."""

    def __init__(
        self,
        rig: RigSpec,
        params: list[Parameter],
        u: np.ndarray,
        y: np.ndarray,
        outputs: tuple[str, ...],
        settings: dict[str, Any],
    ) -> None:
        self.rig, self.params, self.u, self.y = rig, params, u, y
        self.outputs, self.settings = outputs, settings
        self.initial = np.array(
            [0.0 if not p.log else rig_value(rig, p.name) for p in params]
        )
        self.signs = np.sign(self.initial) + (self.initial == 0)
        self.sigma = np.ones(len(outputs))
        self.count = 0

    # ---- coordinates: log |value| (sign kept) or the value itself
    def values(self, x: np.ndarray) -> np.ndarray:
        out = np.array(x, dtype=float)
        for i, p in enumerate(self.params):
            if p.log:
                out[i] = self.signs[i] * math.exp(x[i])
        return out

    def coordinates(self, values: np.ndarray) -> np.ndarray:
        return np.array(
            [math.log(abs(v)) if p.log else v for p, v in zip(self.params, values, strict=True)]
        )

    def describe(self, x: np.ndarray) -> str:
        return ", ".join(
            f"{p.name} = {v:.4g} {p.unit}".rstrip()
            for p, v in zip(self.params, self.values(x), strict=True)
        )

    def predict(self, x: np.ndarray) -> np.ndarray:
        self.count += 1
        values = dict(zip((p.name for p in self.params), self.values(x), strict=True))
        rig = with_values(self.rig, values)
        model = GreyBoxModel(rig, self.settings["Ts"], self.outputs, **self._model_kwargs())
        y = model.simulate(self.u)
        for j, name in enumerate(self.outputs):
            y[:, j] += values.get(f"offset.{name}", 0.0)
        return y

    def _model_kwargs(self) -> dict[str, Any]:
        s = self.settings
        return {
            "delay": s["delay"],
            "n_modes": s["n_modes"],
            "damping": s["damping"],
            "static_correction": s["static_correction"],
        }

    def residuals(self, x: np.ndarray, mask: np.ndarray) -> np.ndarray:
        try:
            e = self.predict(x) - self.y
        except (InputError, np.linalg.LinAlgError, ValueError):
            return np.full(int(mask.sum()) * len(self.outputs), 1e6)
        return (e[mask] / self.sigma).ravel()

    def noise_levels(self, x: np.ndarray, mask: np.ndarray) -> np.ndarray:
        """RMS of each output's residual (the ML estimate of its noise level), V; floored
        at 1e-9 of the output's range so an exact fit cannot divide by zero."""
        e = self.predict(x) - self.y
        rms = np.sqrt(np.mean(e[mask] ** 2, axis=0))
        floor = 1e-9 * np.maximum(np.ptp(self.y, axis=0), 1e-12)
        return np.maximum(rms, floor)

    def unexcited(self, x: np.ndarray) -> list[str]:
        """The parameters whose sensitivity at ``x`` is nil: a forward difference of 1e-4
        (relative, or 1e-4 V for an offset) changes the whitened residuals by less than
        1e-9 of the most sensitive parameter's change."""
        base = self.residuals(x, np.ones(self.y.shape[0], dtype=bool))
        norms = []
        for i in range(x.size):
            step = np.zeros_like(x)
            step[i] = 1e-4
            moved = self.residuals(x + step, np.ones(self.y.shape[0], dtype=bool))
            norms.append(float(np.linalg.norm(moved - base)))
        top = max(norms)
        return [p.name for p, v in zip(self.params, norms, strict=True) if v <= 1e-9 * top]

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """A factor 10 either side of the data sheet (log coordinates); offsets free."""
        x0 = self.coordinates(np.where(self.initial == 0, 1.0, self.initial))
        log = np.array([p.log for p in self.params])
        lo = np.where(log, x0 - math.log(10), -np.inf)
        hi = np.where(log, x0 + math.log(10), np.inf)
        return lo, hi

    def solve(self, x: np.ndarray, mask: np.ndarray) -> Any:
        lo, hi = self.bounds()
        return scipy.optimize.least_squares(
            self.residuals,
            np.clip(x, lo + 1e-9, hi - 1e-9),
            args=(mask,),
            bounds=(lo, hi),
            x_scale="jac",
            xtol=1e-10,
            ftol=1e-10,
            gtol=1e-10,
            max_nfev=100 * len(x),
        )

    def start(self) -> np.ndarray:
        """The data sheet, with the modulus and the hub inertia moved so that the model's
        two lowest free-hub frequencies match the data's spectral peaks (when both are
        fitted and the data show both peaks)."""
        values = np.where(np.array([p.log for p in self.params]), self.initial, 0.0)
        for j, name in enumerate(self.outputs):  # offsets: the first sample
            if f"offset.{name}" in [p.name for p in self.params]:
                values[[p.name for p in self.params].index(f"offset.{name}")] = self.y[0, j]
        x = self.coordinates(values)
        names = [p.name for p in self.params]
        if "beam.youngs_modulus" not in names:
            return x
        peaks = self.spectral_peaks()
        if peaks is None:
            return x
        from reduced_model import AssumedModesModel

        free = ["beam.youngs_modulus", *(["hub.inertia"] if "hub.inertia" in names else [])]
        index = [names.index(n) for n in free]

        def mismatch(z: np.ndarray) -> np.ndarray:
            trial = dict(zip(free, np.exp(z), strict=True))
            model = AssumedModesModel(with_values(self.rig, trial), 2)
            omega = model.natural_frequencies("free")
            return np.log(omega[: len(z)] / peaks[: len(z)])

        z = scipy.optimize.least_squares(mismatch, x[index]).x
        if np.all(np.abs(z - x[index]) < math.log(3)):  # a plausible correction only
            x[index] = z
        return x

    def spectral_peaks(self) -> np.ndarray | None:
        """The two lowest flexible frequencies of the data, rad/s: the largest peak of the
        outputs' spectrum within a factor 1.6 of each of the data sheet's two lowest
        free-hub frequencies (None when a band has no clear peak)."""
        from reduced_model import AssumedModesModel

        guess = AssumedModesModel(self.rig, 2).natural_frequencies("free")
        ts = self.settings["Ts"]
        d = np.diff(self.y, axis=0)
        d = d - d.mean(axis=0)
        n = 1 << math.ceil(math.log2(8 * d.shape[0]))
        spectrum = np.abs(np.fft.rfft(d * np.hanning(d.shape[0])[:, None], n, axis=0))
        spectrum /= np.maximum(spectrum.max(axis=0), 1e-300)
        total = spectrum.sum(axis=1)
        omega = 2 * math.pi * np.fft.rfftfreq(n, ts)
        peaks = []
        for w in guess:
            band = (omega > w / 1.6) & (omega < min(w * 1.6, math.pi / ts))
            if band.sum() < 3:
                return None
            values = total[band]
            k = int(np.argmax(values))
            if k in (0, values.size - 1) or values[k] < 3 * np.median(values):
                return None
            peaks.append(omega[band][k])
        return np.array(peaks)

    def result(self, x: np.ndarray, sol: Any, mask: np.ndarray) -> IdentificationResult:
        jac = np.asarray(sol.jac, dtype=float)
        n_res, n_par = jac.shape
        dof = max(n_res - n_par, 1)
        s2 = float(np.sum(sol.fun**2) / dof)
        _, sv, vt = np.linalg.svd(jac, full_matrices=False)
        names = [p.name for p in self.params]
        tiny = sv < sv[0] * 1e-10
        if tiny.any():
            null = vt[np.argmax(tiny)]
            involved = [names[i] for i in np.flatnonzero(np.abs(null) > 0.3)]
            raise IdentificationError(
                f"the data do not determine {involved}: only their combination enters the "
                f"fit (singular values {sv[-1]:.3g} of {sv[0]:.3g}); fix all but one of them "
                "(--fix NAME) or add a test that excites them separately"
            )
        cov = s2 * (vt.T / sv**2) @ vt
        se = np.sqrt(np.diag(cov))
        corr = cov / np.outer(se, se)
        values = self.values(x)
        undetermined = [
            f"{p.name} (relative standard error {se[i]:.2g})"
            for i, p in enumerate(self.params)
            if p.log and se[i] > UNDETERMINED
        ]
        if undetermined:
            raise IdentificationError(
                f"the data do not determine {undetermined}: fix them at the data sheet "
                "(--fix NAME), or record a test that excites them (python -m studies "
                "experiment: the motor pulse for the hub and the motor, the actuator step "
                "for the films)"
            )
        lower, upper = np.empty(n_par), np.empty(n_par)
        for i, p in enumerate(self.params):
            if p.log:
                a, b = sorted(self.signs[i] * np.exp(x[i] + np.array([-1.96, 1.96]) * se[i]))
            else:
                a, b = x[i] - 1.96 * se[i], x[i] + 1.96 * se[i]
            lower[i], upper[i] = a, b
        notes = []
        for i in range(n_par):
            for j in range(i + 1, n_par):
                if abs(corr[i, j]) > CORRELATED:
                    notes.append(
                        f"{names[i]} and {names[j]} are correlated ({corr[i, j]:+.3f}): the "
                        "data determine mainly their combination"
                    )
        for note in notes:
            warnings.warn(note, stacklevel=3)
        hit = [names[i] for i in np.flatnonzero(sol.active_mask != 0)]
        if hit:
            raise IdentificationError(
                f"{hit} reached the bound of a factor 10 from the data sheet: the data sheet "
                "is far off or the model cannot explain the data (check the file's units "
                "and signs)"
            )
        e = self.predict(x) - self.y
        rms = np.sqrt(np.mean(e[mask] ** 2, axis=0))
        floor = noise_floor(self.y)
        units = self.rig.output_units
        for j, name in enumerate(self.outputs):  # a count's own noise: 1 / sqrt(12) counts
            if units.get(name) == "counts":
                floor[j] = max(floor[j], 1.0 / math.sqrt(12.0))
        for j, name in enumerate(self.outputs):
            if rms[j] > UNEXPLAINED * floor[j]:
                unit = units.get(name, "V")
                note = (
                    f"{name}: the fit leaves {rms[j]:.3g} {unit} RMS unexplained, "
                    f"{rms[j] / floor[j]:.0f} times the data's own noise level "
                    f"({floor[j]:.3g} {unit}, from its third differences): a model error (dry "
                    "friction, another damping, a missing mode or sensor, wrong signs or "
                    "units); the intervals assume white residuals and are too narrow"
                )
                notes.append(note)
                warnings.warn(note, stacklevel=3)
        rig = with_values(self.rig, dict(zip(names, values, strict=True)))
        return IdentificationResult(
            rig=rig,
            datasheet=self.rig,
            parameters=list(self.params),
            values=values,
            initial=self.initial,
            lower=lower,
            upper=upper,
            std_log=se,
            correlation=corr,
            singular_values=sv,
            residual_rms=dict(zip(self.outputs, map(float, rms), strict=True)),
            noise=dict(zip(self.outputs, map(float, self.sigma), strict=True)),
            outputs=self.outputs,
            settings={**self.settings, "residual_variance": s2, "n_samples": int(mask.sum())},
            warnings=notes,
            n_evaluations=self.count,
        )


@functools.lru_cache(maxsize=16)
def identified_rig(
    truth: RigSpec, datasheet: RigSpec, *, seed: int = 0, Ts: float = 0.01, delay: float = 0.0
) -> RigSpec:
    """The rig a designer identifies on ``truth`` from its data sheet (issue 23's study).

    The recommended tests (:class:`studies.experiment.ExperimentSpec`: a motor pulse and
    an actuator step of 5 s each, the default noise and 16-bit ADCs) run on the FEM truth
    at the run's sample time and loop delay, with noise seed ``seed``; :func:`identify`
    with its defaults, started from ``datasheet``, fits them. Remembered per process:
    every case of a study with the same truth identifies it once.

    Parameters
    ----------
    truth : RigSpec
        The rig as built (imperfections included).
    datasheet : RigSpec
        What the designer starts from.
    seed : int
        Noise seed of the tests.
    Ts, delay : float
        The loop's sample time and computational delay, s.

    Returns
    -------
    RigSpec
        The identified rig (:attr:`IdentificationResult.rig`).

    Raises
    ------
    IdentificationError
        The fit failed (named by :func:`identify`).
    """
    from studies.experiment import ExperimentSpec, run_experiment

    data = run_experiment(truth, ExperimentSpec(Ts=Ts, delay=delay, seed=seed))
    with warnings.catch_warnings():
        # Correlated parameters are expected on these tests (docs/identification.md); the
        # fit's own errors still raise.
        warnings.simplefilter("ignore")
        return identify(data, datasheet).rig
