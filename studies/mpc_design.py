"""The MPC's design rules: every setting :func:`studies.controllers.make_mpc` derives.

Issue 21 item 1 ("a design procedure, not a tuning"). Each rule turns what the designer
believes about the rig (a ``RigSpec``, the predictor's rig) and the loop (sample time, set
point) into one setting, with its reason in docs/controller.md, "The design procedure":

- :func:`predictor_modes`: the flexible modes of the predictor (every free-hub mode the
  sampled loop resolves, at least the first);
- :func:`time_optimal_move` and :func:`design_horizon`: the prediction horizon by G5's rule
  (p - m samples at least as long as the predicted settling time of the rig's hub);
- :func:`move_weight_factor`: the motor move weight on the rig's own input scale;
- :func:`vibration_output`: a rig that measures no vibration still prices it, with the
  predictor's own tip deflection as an unmeasured output;
- :func:`inputs_without_effect`: an input that cannot move an output is dropped (its
  column of B set to zero: it stays at 0 V and leaves the terminal cost);
- :class:`MPCDesign`: what the design used, with the reasons (the report prints it).

Nothing here is a rig's number: the reference values belong to the paper's rig
(``RigSpec.paper()``), on which the tunings were designed (docs/controller.md, "Defaults
that hold under plant mismatch"), and every rule gives that rig exactly its settings.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
import scipy.linalg

from fem_plant.errors import InputError
from fem_plant.rig import RigSpec

__all__ = [
    "DESIGN_SET_POINT",
    "HUB_SETTLING_BAND",
    "MAX_DERIVED_P",
    "MODE_SAMPLES_PER_PERIOD",
    "UNMEASURED_NOISE_FACTOR",
    "MPCDesign",
    "design_horizon",
    "hub_lag_settling_time",
    "inputs_without_effect",
    "linear_hub_settling_time",
    "move_weight_factor",
    "predictor_modes",
    "rigid_input_scale",
    "time_optimal_move",
    "vibration_output",
]

#: The set point a horizon is designed for when none is given, rad: the paper's 57 degrees
#: (G8: 0.9948 rad).
DESIGN_SET_POINT = 0.9948
#: The hub's settling band of G5's rule: 95 % ("about the 95 % settling time of the hub").
HUB_SETTLING_BAND = 0.05
#: A free-hub mode is kept in the predictor if a period spans at least this many samples
#: (omega Ts <= 2 pi / 20: the zero-order hold's phase lag at omega, omega Ts / 2, at most
#: 9 degrees); the first flexible mode is always kept.
MODE_SAMPLES_PER_PERIOD = 20
#: The filter's noise level on an unmeasured output (:func:`vibration_output`), in its own
#: scales: its Kalman gain column is then about 1e-12 of a measured one's.
UNMEASURED_NOISE_FACTOR = 1.0e6
#: The longest derived horizon, samples (4 s at the paper's Ts): a rig whose hub lag and
#: move both outlast it gets this p, and the design record says so.
MAX_DERIVED_P = 400
#: An input is without effect if its full-span step moves no scaled output by more than
#: this fraction of what the most effective input moves (:func:`inputs_without_effect`).
NEGLIGIBLE_EFFECT = 1.0e-9


@dataclass(frozen=True)
class MPCDesign:
    """What :func:`studies.controllers.make_mpc` derived, and why.

    Attributes
    ----------
    p, m : int
        The horizons used, samples.
    hub_settling_time : float
        The predicted settling time of the hub the horizon spans, s (nan if p was given).
    horizon_rule : str
        Which term of :func:`design_horizon` set it (or "given").
    output_weights : tuple of float
        W_y used, on scaled outputs (one per output).
    move_weights : tuple of float
        W_du used, on scaled moves (one per input).
    move_weight_factor : float
        The rig-scale factor on the tuning's motor move weight (1 on the paper's rig).
    terminal_weight : float
        The terminal weight actually used (0 where the tail is not well defined).
    terminal_note : str
        Why the terminal weight differs from the tuning's ("" if it does not).
    vibration_output : str
        ``"measured"`` or ``"predicted tip deflection"`` (a rig that measures no vibration).
    dropped_inputs : tuple of str
        Inputs without effect, dropped from the prediction.
    """

    p: int
    m: int
    hub_settling_time: float
    horizon_rule: str
    output_weights: tuple[float, ...]
    move_weights: tuple[float, ...]
    move_weight_factor: float
    terminal_weight: float
    terminal_note: str
    vibration_output: str
    dropped_inputs: tuple[str, ...]

    def text(self) -> str:
        """One line for reports: the weights and the terminal weight used, the horizon and
        the rule that set it, the vibration the cost prices, the inputs dropped."""

        def listed(values: tuple[float, ...]) -> str:
            return "[" + ", ".join(f"{v:.3g}" for v in values) + "]"

        horizon = (
            f"p = {self.p} (given)"
            if self.horizon_rule == "given"
            else f"p = {self.p} ({self.horizon_rule}: hub settling {self.hub_settling_time:.3g} s)"
        )
        parts = [
            f"output weights {listed(self.output_weights)}, move weights "
            f"{listed(self.move_weights)}, terminal weight {self.terminal_weight:g}"
            + (f" ({self.terminal_note})" if self.terminal_note else ""),
            horizon,
            f"vibration: {self.vibration_output}",
        ]
        if self.dropped_inputs:
            parts.append("inputs without effect dropped: " + ", ".join(self.dropped_inputs))
        return "; ".join(parts)


# ----------------------------------------------------------------------------- modes
def predictor_modes(rig: RigSpec, Ts: float, *, limit: int = 8) -> int:
    """The number of flexible modes of the predictor for sample time ``Ts`` (s).

    Every free-hub mode whose period spans at least :data:`MODE_SAMPLES_PER_PERIOD`
    samples (``omega_i Ts <= 2 pi / 20``), at least the first: the sampled loop can act on
    such a mode with little phase lag from the hold, and a mode faster than that is seen by
    the loop mostly through its static compliance. The paper's rig at Ts = 10 ms: 11.6 rad/s
    is kept, 61.4 rad/s (omega Ts = 0.61 > 0.31) is not: 1 mode, the paper's.

    Parameters
    ----------
    rig : RigSpec
        The designer's rig.
    Ts : float
        Sample time, s (> 0).
    limit : int
        The most modes returned (and the model size used to find them).
    """
    from reduced_model import AssumedModesModel

    if not (isinstance(Ts, int | float) and math.isfinite(Ts) and Ts > 0):
        raise InputError(f"Ts: must be a positive sample time in s, got {Ts!r}")
    omega = AssumedModesModel(rig, limit).natural_frequencies(hub="free")
    kept = int(np.count_nonzero(omega * Ts <= 2.0 * math.pi / MODE_SAMPLES_PER_PERIOD))
    return max(1, min(kept, limit))


# --------------------------------------------------------------------------- horizon
def hub_lag_settling_time(rig: RigSpec) -> float:
    """The 95 % settling time of the rigid hub's lag, ``3 J / B``, s (inf without friction).

    G5: the hub's rate after a motor-voltage step is first order with ``tau = J / B``
    (``J = rig.rigid_inertia``, B the first-order hub's friction, a motor's back-EMF
    included, M1); 0.631 s on the paper's rig.
    """
    friction = rig.first_order_hub.friction
    return math.inf if friction == 0.0 else 3.0 * rig.rigid_inertia / friction


def time_optimal_move(theta: float, inertia: float, friction: float, torque: float) -> float:
    """Duration of the time-optimal rest-to-rest move of the rigid first-order hub, s.

    ``J theta'' + B theta' = T u`` with ``|u| <= 1``: full torque for ``t1``, full reverse
    torque until the hub stops at ``theta``. Closed form for ``B = 0``,
    ``2 sqrt(theta J / T)``; with friction the switch time ``t1`` is found by bisection on
    the closed-form distance (monotone in ``t1``).

    Parameters
    ----------
    theta : float
        The move, rad (> 0).
    inertia : float
        J, kg m^2 (> 0).
    friction : float
        B, N m s/rad (>= 0).
    torque : float
        The largest torque T, N m (> 0).
    """
    for name, value in (("theta", theta), ("inertia", inertia), ("torque", torque)):
        if not (math.isfinite(value) and value > 0):
            raise InputError(f"{name}: must be positive and finite, got {value!r}")
    if not (math.isfinite(friction) and friction >= 0):
        raise InputError(f"friction: must be >= 0 and finite, got {friction!r}")
    if friction == 0.0:
        return 2.0 * math.sqrt(theta * inertia / torque)
    tau, speed = inertia / friction, torque / friction  # lag and top speed

    def distance(t1: float) -> tuple[float, float]:
        w0 = speed * -math.expm1(-t1 / tau)  # rate at the switch
        x1 = speed * (t1 + tau * math.expm1(-t1 / tau))
        t2 = tau * math.log1p(w0 / speed)  # braking with -T until the hub stops
        x2 = (w0 + speed) * tau * -math.expm1(-t2 / tau) - speed * t2
        return x1 + x2, t1 + t2

    lo, hi = 0.0, 2.0 * math.sqrt(theta * inertia / torque) + theta / speed + tau
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if distance(mid)[0] < theta:
            lo = mid
        else:
            hi = mid
    return distance(0.5 * (lo + hi))[1]


def linear_hub_settling_time(
    model: Any,
    input_scale: np.ndarray,
    output_scale: np.ndarray,
    output_weights: np.ndarray,
    move_weights: np.ndarray,
    *,
    band: float = HUB_SETTLING_BAND,
    duration: float = 30.0,
) -> float:
    """The hub's settling time under the unconstrained infinite-horizon law of cost (35), s.

    The law the terminal cost assumes after the horizon (:mod:`mpc.terminal`): the DARE on
    the predictor with the scaled moves as input, W_y on the scaled outputs, W_du on the
    moves. Its response from the hub one radian short of the set point, everything else at
    rest (a set-point step: the hub angle is an integrator, so this is the deviation from
    the new steady state), settles into ``band`` radians at the returned time; amplitude-
    free (linear). State 0 of ``model`` must be the hub angle (``AssumedModesModel``'s).
    Inputs without effect (zero columns of B) are left out. inf where the cost has no
    stabilising law (the Riccati equation has no solution).
    """
    A, B, C = (np.asarray(getattr(model, k), dtype=float) for k in ("A", "B", "C"))
    Ts = float(model.Ts)
    keep = np.flatnonzero(np.any(B != 0.0, axis=0))
    Bs = B[:, keep] * np.asarray(input_scale, dtype=float)[keep]
    Cs = C / np.asarray(output_scale, dtype=float)[:, None]
    n, nu = Bs.shape
    Az = np.block([[A, Bs], [np.zeros((nu, n)), np.eye(nu)]])
    Bz = np.vstack([Bs, np.eye(nu)])
    Wy = np.asarray(output_weights, dtype=float)[:, None]
    Cz = np.hstack([Cs * Wy, np.zeros((C.shape[0], nu))])
    Q = Cz.T @ Cz
    R = np.diag(np.asarray(move_weights, dtype=float)[keep] ** 2)
    try:
        P = scipy.linalg.solve_discrete_are(Az, Bz, Q, R)
    except (np.linalg.LinAlgError, ValueError):
        # No stabilising law of this cost (a mode no output sees and no input damps, or a
        # steady state that is not unique: the arrays' one-mode predictor): the move has
        # no linear settling time, and the horizon falls back on the hub's lag.
        return math.inf
    K = np.linalg.solve(R + Bz.T @ P @ Bz, Bz.T @ P @ Az)
    closed = Az - Bz @ K
    z = np.zeros(n + nu)
    z[0] = -1.0
    # The hub angle theta_k = e_0^T closed^k z, in blocks of 64 steps: the rows e_0^T
    # closed^j (j < 64) once, then one block per product (the same numbers as stepping).
    block = 64
    rows = np.empty((block, n + nu))
    rows[0] = np.eye(n + nu)[0]
    for j in range(1, block):
        rows[j] = rows[j - 1] @ closed
    jump = np.linalg.matrix_power(closed, block)
    steps = round(duration / Ts)
    last = 0
    for start in range(0, steps + 1, block):
        theta = rows @ z  # theta at start, ..., start + 63
        above = np.flatnonzero(np.abs(theta) > band)
        if above.size:
            last = start + int(above[-1])
        z = jump @ z
    last = min(last, steps)
    return (last + 1) * Ts if last else Ts


def design_horizon(
    lag_settling: float, move_settling: float, Ts: float, m: int
) -> tuple[int, float, str]:
    """G5's horizon: ``p - m`` whole blocks of ``m`` samples spanning the hub's settling.

    The hub's predicted settling time is the shorter of two (``docs/controller.md``, "The
    horizon"): its lag's (``3 J / B``, G5: a move's whole effect on the hub's rate is in
    view after it) and the move's (the time-optimal move to the set point plus the linear
    law's settling, the time the manoeuvre itself takes; what matters on a hub with little
    friction, whose lag never settles). ``p - m`` is that in samples, rounded up to whole
    blocks of ``m`` (the paper's rig: 0.631 s, 64 samples, 13 blocks: p = 70).

    Returns
    -------
    p : int
    settling : float
        The settling time used, s.
    rule : str
        ``"hub lag 3 J / B"`` or ``"move"``.
    """
    settling, rule = (
        (lag_settling, "hub lag 3 J / B")
        if lag_settling <= move_settling
        else (move_settling, "move: time-optimal + linear law")
    )
    if not math.isfinite(settling):  # a frictionless hub whose cost has no linear law
        blocks = max((MAX_DERIVED_P - m) // m, 1)
        return m * blocks + m, settling, "no finite settling time: the longest derived p"
    blocks = max(math.ceil(settling / (m * Ts) - 1e-9), 1)
    if m * blocks + m > MAX_DERIVED_P:
        blocks = max((MAX_DERIVED_P - m) // m, 1)
        rule += f", capped at {MAX_DERIVED_P} samples"
    return m * blocks + m, settling, rule


# --------------------------------------------------------------------------- weights
def rigid_input_scale(rig: RigSpec) -> float:
    """The rig's own motor-voltage scale, V: ``J omega_1^2 / k_u`` (one radian).

    The voltage whose torque gives the rigid rig (``rig.rigid_inertia``) one radian of
    angle in the time scale of its first clamped mode (``1 / omega_1``, the exact stepped
    beam's, as the PD baseline's rule): a rig 10 times heavier, with the same beam
    frequency, has a 10 times larger scale.
    """
    from reduced_model import SteppedBeam

    hub = rig.first_order_hub
    k_u = float(hub.torque_constant or 0.0)
    if k_u <= 0.0:
        raise InputError(f"hub.torque_constant: must be > 0 for the MPC's design, got {k_u!r}")
    omega_1 = float(SteppedBeam.from_rig(rig).frequencies(1, hub="clamped")[0])
    return rig.rigid_inertia * omega_1**2 / k_u


@lru_cache(maxsize=1)
def _paper_span_per_scale() -> float:
    paper = RigSpec.paper()
    amp = paper.amplifier
    return (amp.motor_voltage_max - amp.motor_voltage_min) / rigid_input_scale(paper)


def move_weight_factor(rig: RigSpec) -> float:
    """The factor on the tuning's motor move weight that puts it on the rig's own scale.

    The tunings' move weights are on moves scaled by the amplifier span (G6), designed on
    the paper's rig. On the rig's own scale (:func:`rigid_input_scale`) the same tuning is
    ``W_du span / u_rig`` there and here, so the factor is ``(span / u_rig) / (span / u_rig)``
    of the paper's: exactly 1 on the paper's rig, 1/10 on a rig 10 times heavier (the same
    motion then costs the same).
    """
    amp = rig.amplifier
    span = amp.motor_voltage_max - amp.motor_voltage_min
    return (span / rigid_input_scale(rig)) / _paper_span_per_scale()


# ------------------------------------------------------------------ vibration output
def vibration_output(rig: RigSpec, model: Any) -> np.ndarray | None:
    """The predictor's tip deflection as a row of C, or None if the rig measures vibration.

    A rig with a film sensor or a vibration sensor in ``rig.sensors`` (one that does not
    read the hub angle) has its vibration in the cost through that output. A rig without
    one (a bare beam, an encoder only) would leave cost (35) pricing the hub angle alone:
    the plan then whips the hub and lets the link ring (the FLEXGAGE rigs: 14 % overshoot,
    237 mm of tip deflection on a 381 mm link). Its v_oc row (zero: no sensor) is then the
    predictor's tip deflection in the hub frame, ``w(L) = sum phi_i(L) q_i`` (m), an output
    the MPC predicts and prices and the filter does not use (:data:`UNMEASURED_NOISE_FACTOR`).

    Parameters
    ----------
    rig : RigSpec
    model : DiscreteModel
        The predictor, with ``state_names`` (``theta``, ``q_1``, ... as
        ``AssumedModesModel.discretize`` names them).

    Returns
    -------
    ndarray, shape (n_states,), or None
    """
    from reduced_model import AssumedModesModel

    if rig.has_sensor or any(s.hub_angle == 0.0 for s in rig.sensor_maps()):
        return None
    names = tuple(getattr(model, "state_names", ()))
    n_modes = sum(1 for s in names if s.startswith("q_") and not s.endswith("_rate"))
    if n_modes == 0:
        return None
    row = AssumedModesModel(rig, n_modes).output_matrix(("tip_deflection",))[0]
    continuous = AssumedModesModel(rig, n_modes).state_names
    coef = dict(zip(continuous, row, strict=True))
    return np.array([float(coef.get(s, 0.0)) for s in names])


def inputs_without_effect(
    model: Any, input_scale: np.ndarray, output_scale: np.ndarray, duration: float = 2.0
) -> list[int]:
    """Indices of the inputs whose full-span step moves no scaled output noticeably.

    Each input's step of its whole span (``input_scale``) from rest, ``duration`` s; an
    input whose largest scaled output over it is at most :data:`NEGLIGIBLE_EFFECT` of the
    most effective input's is without effect (no actuator: a zero column of B; or one so
    weak it cannot matter). Dropping it (zeroing its column) keeps the MPC's shape, leaves
    it at 0 V, and leaves it out of the terminal cost's steady state (:mod:`mpc.terminal`).
    """
    A, B, C = (np.asarray(getattr(model, k), dtype=float) for k in ("A", "B", "C"))
    steps = max(1, round(duration / float(model.Ts)))
    Bs = B * np.asarray(input_scale, dtype=float)[None, :]
    Cs = C / np.asarray(output_scale, dtype=float)[:, None]
    x = np.zeros_like(Bs)
    peak = np.zeros(B.shape[1])
    for _ in range(steps):
        x = A @ x + Bs
        peak = np.maximum(peak, np.max(np.abs(Cs @ x), axis=0))
    top = float(np.max(peak))
    return [j for j in range(B.shape[1]) if peak[j] <= NEGLIGIBLE_EFFECT * top]
