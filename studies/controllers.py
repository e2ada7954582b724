"""The one place where controller settings are derived from a rig.

:mod:`mpc` knows nothing of the rig; the functions here turn what the designer believes
about the rig (a ``RigSpec``, normally the predictor's rig, not the truth) into the
settings of the paper's two controllers, each number from the rig or from a documented
rule (docs/modeling.md G5, G6, G8; ``docs/controller.md``, "Settings derived from the rig").

- :func:`make_mpc`: the MPC's input bounds (the amplifier limits, G8), scale factors and
  Kalman filter noise levels, on a given discrete predictor model.
- :func:`make_pi`: the symmetric-optimum PI on the hub's rigid-body dynamics
  (``rig.rigid_inertia``: hub, beam, tip mass, hub radius) with the motor amplifier's limits.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import numpy as np

from fem_plant.errors import InputError, InputTypeError
from fem_plant.rig import EncoderSpec, RigSpec
from mpc import KalmanEstimator, LinearMPC, MPCError, PDController, PIController
from mpc.defaults import HORIZON_M
from mpc.pd import PD_BANDWIDTH_RATIO, PD_DAMPING, PD_FILTER_RATIO
from studies.loop_design import LoopDesign, loop_design_settings

__all__ = [
    "DEFAULT_TUNING",
    "PD_BANDWIDTH_RATIO",
    "PD_DAMPING",
    "PD_FILTER_RATIO",
    "SILENT_OUTPUT_SCALE",
    "TUNINGS",
    "MPCTuning",
    "make_mpc",
    "make_pd",
    "make_pi",
]


@dataclass(frozen=True)
class MPCTuning:
    """The MPC's design knobs, each dimensionless or relative to a rig quantity.

    Attributes
    ----------
    move_weights : tuple of float
        W_du on scaled moves (v_m, v_p) (G6).
    terminal_weight : float
        Factor on the infinite-horizon tail of cost (35) at step p (:mod:`mpc.terminal`).
    v_oc_scale_fraction : float
        The v_oc scale as a fraction of the sensor's peak reading in the predictor's
        response to a full motor-voltage step from rest (0.0777 V on the paper's rig): with
        unit output weights (the paper's W_y) this is the vibration weight.
    encoder_noise_rad : float
        Encoder measurement noise std of the filter, rad of hub angle (times k_theta in V).
    sensor_noise_fraction : float
        Sensor measurement noise std, fraction of the v_oc scale.
    input_noise_fraction : float
        White noise on the inputs (process noise through B), fraction of each amplifier span.
    input_disturbance_fraction : float
        Noise driving the v_m input integrator, fraction of the motor amplifier span per
        sample.
    tip_scale_fraction : float
        On a rig that measures no vibration, the scale of the predicted tip deflection that
        takes v_oc's place in the cost (:func:`studies.mpc_design.vibration_output`), as a
        fraction of the link length: the tip deflection the tuning's v_oc scale stands for
        on the paper's rig (v_oc_scale_fraction x 0.0777 V x 2.507 m/V of the first mode,
        over L = 1 m: 0.0838 balanced, 0.0711 robust).
    unmeasured_terminal_weight : float
        The terminal weight on such a rig (1: the whole infinite-horizon tail). Where no
        sensor shows the vibration, what the horizon leaves ringing is seen by nothing but
        the tail; the tunings' own terminal weights were chosen with the paper's measured
        v_oc (docs/controller.md, "The design procedure": 0.095 leaves the film-less rigs
        1.3 to 4 % overshoot, 1 at most 0.56 %).
    """

    move_weights: tuple[float, float]
    terminal_weight: float
    v_oc_scale_fraction: float
    encoder_noise_rad: float
    sensor_noise_fraction: float
    input_noise_fraction: float
    input_disturbance_fraction: float
    tip_scale_fraction: float = 0.0838
    unmeasured_terminal_weight: float = 1.0

    def __post_init__(self) -> None:
        if not (
            math.isfinite(self.unmeasured_terminal_weight) and self.unmeasured_terminal_weight >= 0
        ):
            raise InputError(
                "unmeasured_terminal_weight: must be >= 0 and finite, got "
                f"{self.unmeasured_terminal_weight!r}"
            )
        if not (math.isfinite(self.tip_scale_fraction) and self.tip_scale_fraction > 0):
            raise InputError(
                f"tip_scale_fraction: must be positive and finite, got {self.tip_scale_fraction!r}"
            )


#: The two tunings, both by documented criteria (docs/controller.md, "Defaults that hold
#: under plant mismatch"), the noise levels being design knobs of the filter, not sensor
#: specifications:
#:
#: * ``"balanced"`` (the default): the largest ratio of the paper scenario's overshoot, peak
#:   tip and residual tip to the previous defaults' (0.010 %, 66.0 mm, 0.259 mm), of the hub
#:   error over 3-5 s on the mismatch set to 1e-4 rad and of 2.5 1/s to the nominal loop's
#:   decay rate, minimised with the settling time no longer than theirs (1.23 s): 0.98
#:   (the peak tip, 64.7 mm, binding; hub error 9.4e-5 rad at EI -30 %, decay 2.57 1/s);
#: * ``"robust"``: the largest worst-case decay rate of the loop's slow poles over the
#:   mismatch set (3.94 1/s against the balanced 2.45), no terminal cost; overshoots 0.62 %.
TUNINGS: Mapping[str, MPCTuning] = MappingProxyType(
    {
        "balanced": MPCTuning(
            move_weights=(0.63, 0.29),
            terminal_weight=0.095,
            v_oc_scale_fraction=0.43,
            encoder_noise_rad=1.2e-4,
            sensor_noise_fraction=0.01,
            input_noise_fraction=0.027,
            input_disturbance_fraction=0.009,
            tip_scale_fraction=0.0838,
        ),
        "robust": MPCTuning(
            move_weights=(0.3, 0.55),
            terminal_weight=0.0,
            v_oc_scale_fraction=0.365,
            encoder_noise_rad=2.5e-4,
            sensor_noise_fraction=0.01,
            input_noise_fraction=0.045,
            input_disturbance_fraction=0.005,
            tip_scale_fraction=0.0711,
        ),
    }
)
#: The tuning :func:`make_mpc` uses unless told otherwise.
DEFAULT_TUNING = "balanced"
#: Disturbance model of the filter: one integrator, on v_m (a torque or amplifier offset),
#: none on v_oc. An output integrator on v_oc explains the predictor's error on the first
#: mode away as a "disturbance": the filter's modal estimate then stays as slow as the
#: open-loop mode (-0.9 +/- 9.9j rad/s whatever the noise levels) and a softer beam is left
#: ringing (issue 13). The hub angle is offset-free with the v_m integrator alone; a
#: constant sensor offset on v_oc would be answered by a constant v_p.
DISTURBANCES = {"output_disturbances": (), "input_disturbances": (0,)}


def _check_rig(rig: object) -> RigSpec:
    if not isinstance(rig, RigSpec):
        raise InputTypeError(f"rig: expected a RigSpec, got {type(rig).__name__}")
    return rig


def _peak_sensor_reading(model: Any, rig: RigSpec, duration: float = 2.0) -> float:
    """Peak |v_oc| of ``model`` after a full motor-voltage step from rest, V."""
    A, B, C = np.asarray(model.A), np.asarray(model.B), np.asarray(model.C)
    u = np.zeros(B.shape[1])  # v_m at its rail, v_p and the arrays' at 0 V
    u[0] = rig.amplifier.motor_voltage_max
    x = np.zeros(A.shape[0])
    peak = 0.0
    for _ in range(max(1, round(duration / float(model.Ts)))):
        x = A @ x + B @ u
        peak = max(peak, abs(float(C[1] @ x)))
    return peak


def _peak_array_readings(model: Any, rig: RigSpec, duration: float = 2.0) -> np.ndarray:
    """Peak |y_j| of every output after the sensor film's (``C[2:]``: the rig's sensors of
    ``rig.sensors``) after a full motor-voltage step from rest, shape (n_y - 2,)."""
    A, B, C = np.asarray(model.A), np.asarray(model.B), np.asarray(model.C)
    u = np.zeros(B.shape[1])
    u[0] = rig.amplifier.motor_voltage_max
    x = np.zeros(A.shape[0])
    peak = np.zeros(C.shape[0] - 2)
    for _ in range(max(1, round(duration / float(model.Ts)))):
        x = A @ x + B @ u
        peak = np.maximum(peak, np.abs(C[2:] @ x))
    return peak


def _array_output_settings(
    rig: RigSpec, model: Any, tuning: MPCTuning
) -> tuple[list[float], list[float]]:
    """Scale and filter noise level of each sensor of ``rig.sensors`` (issue 20), in order.

    A sensor that reads the hub angle (an encoder in counts, a ground-fixed tip position
    sensor: ``SensorMap.hub_angle != 0``) is scaled as v_theta is, by its reading of one
    radian, and its noise is the tuning's encoder noise in its units; an encoder's is at
    least its quantization's RMS, 1 / sqrt(12) counts. A vibration sensor (strain gauge,
    accelerometer, tip deflection, piezo film) is scaled as v_oc is, by the tuning's
    fraction of its peak reading after a full motor step, with the sensor noise fraction
    of that (:data:`SILENT_OUTPUT_SCALE` when it reads nothing).
    """
    if not rig.sensors:
        return [], []
    peaks = _peak_array_readings(model, rig)
    scales, noise = [], []
    for sensor, smap, peak in zip(rig.sensors, rig.sensor_maps(), peaks, strict=True):
        if smap.hub_angle != 0.0:
            scale = abs(smap.hub_angle)  # one radian of hub angle (G8's scale of v_theta)
            std = scale * tuning.encoder_noise_rad
            if isinstance(sensor, EncoderSpec):
                std = max(std, ENCODER_QUANTIZATION_STD)
        else:
            scale = tuning.v_oc_scale_fraction * peak if peak > 0.0 else SILENT_OUTPUT_SCALE
            std = tuning.sensor_noise_fraction * scale
        scales.append(float(scale))
        noise.append(float(std))
    return scales, noise


#: RMS of an encoder's quantization to whole counts, counts: the least noise level the
#: filter assumes on an encoder output in counts (issue 20 item 4).
ENCODER_QUANTIZATION_STD = 1.0 / math.sqrt(12.0)


def _tuning(tuning: object) -> MPCTuning:
    if isinstance(tuning, MPCTuning):
        return tuning
    if not isinstance(tuning, str) or tuning not in TUNINGS:
        raise InputError(
            f"tuning: expected one of {sorted(TUNINGS)} or an MPCTuning, got {tuning!r}"
        )
    return TUNINGS[tuning]


#: The v_oc scale of a predictor whose v_oc reads nothing (a rig without a sensor: the row
#: of C is zero), V. Any positive value gives the same controller: the zero row adds nothing
#: to the QP (its predictions are 0, as is its reference) nor to the Kalman gain (whose
#: column for that output is ``P C_j^T / R_j = 0``); it only has to be > 0, and with it the
#: filter's noise level on v_oc, ``sensor_noise_fraction`` of it (docs/controller.md,
#: "Rigs without films").
SILENT_OUTPUT_SCALE = 1.0


def _mpc_settings(rig: RigSpec, model: Any, tuning: MPCTuning) -> dict[str, Any]:
    """The rig-derived keyword arguments of :class:`mpc.LinearMPC` and its estimator.

    Returns a dict with ``u_min``, ``u_max``, ``input_scale``, ``output_scale`` (V) and
    ``estimator_options`` (the :class:`mpc.KalmanEstimator` noise levels, V).
    """
    lower, upper = rig.input_lower, rig.input_upper  # the arrays' rails after v_m, v_p
    span = upper - lower
    k_theta = rig.hub.encoder_gain
    peak = _peak_sensor_reading(model, rig)
    # Without a sensor v_oc reads 0 V whatever the motor does: a scale of its own.
    v_oc_scale = tuning.v_oc_scale_fraction * peak if peak > 0.0 else SILENT_OUTPUT_SCALE
    array_scales, array_noise = _array_output_settings(rig, model, tuning)
    # One radian on the encoder (G8).
    output_scale = np.array([k_theta * 1.0, v_oc_scale, *array_scales])
    return {
        "u_min": lower,
        "u_max": upper,
        "input_scale": span,
        "output_scale": output_scale,
        "estimator_options": {
            "measurement_noise_std": np.array(
                [
                    k_theta * tuning.encoder_noise_rad,
                    tuning.sensor_noise_fraction * v_oc_scale,
                    *array_noise,
                ]
            ),
            "input_noise_std": tuning.input_noise_fraction * span,
            "input_disturbance_noise_std": tuning.input_disturbance_fraction * span,
            **DISTURBANCES,
        },
    }


def make_mpc(
    rig: RigSpec,
    model: Any,
    *,
    p: int | None = None,
    m: int = HORIZON_M,
    output_weights: Any = None,
    move_weights: Any = None,
    tuning: str | MPCTuning = DEFAULT_TUNING,
    set_point: float | None = None,
    scale_to_rig: bool = True,
    loop: LoopDesign | None = None,
    **options: Any,
) -> LinearMPC:
    """The paper's MPC on ``model``, every setting derived from ``rig`` by a stated rule.

    The design procedure (issue 21 item 1; docs/controller.md, "The design procedure",
    whose numbering this follows; :mod:`studies.mpc_design` holds each rule). Rule 1, the
    predictor's modes, is the caller's (:func:`~studies.mpc_design.predictor_modes`, the
    paper job's default); then, in this order:

    3. a rig that measures no vibration prices the predictor's tip deflection instead
       (:func:`~studies.mpc_design.vibration_output`), scaled by the tuning's
       ``tip_scale_fraction`` of the link length;
    4. an input without effect is dropped (:func:`~studies.mpc_design.inputs_without_effect`);
    5. the motor move weight and filter noise on the rig's own scale
       (:func:`~studies.mpc_design.move_weight_factor`, 1 on the paper's rig; G6);
    2. the horizon p by G5's rule (:func:`~studies.mpc_design.design_horizon`), from the
       weights of 5 and the predictor of 3 and 4;
    6. the terminal cost only where its steady state is unique (the tuning's weight; on a
       rig of rule 3 its ``unmeasured_terminal_weight``, the whole tail); otherwise 0, the
       paper's cost (35), and the design record says why.

    Parameters
    ----------
    rig : RigSpec
        What the designer believes the rig is (the predictor's rig).
    model : DiscreteModel
        The discrete predictor, inputs [v_m, v_p] V, outputs [v_theta, v_oc] V, e.g.
        ``AssumedModesModel(rig, 1).discretize(0.01)``; on a rig with arrays (issue 20)
        its inputs and outputs are the rig's, ``rig.input_names`` and
        ``rig.output_names`` (``discretize``'s default).
    p : int, optional
        Prediction horizon, steps; None: derived (G5's rule, 70 on the paper's rig).
    m : int
        Control horizon, steps (the paper: 5).
    output_weights, move_weights : array_like, optional
        W_y (n_y,) and W_du (n_u,) on scaled variables (None: 1 and the tuning's move
        weights, the motor's on the rig's scale; an array actuator takes v_p's).
    tuning : str or MPCTuning
        A name in :data:`TUNINGS` (default ``"balanced"``; ``"robust"`` for the largest
        robust decay) or an :class:`MPCTuning`: the move weights, the terminal weight and
        the filter's noise levels.
    set_point : float, optional
        The hub move the horizon is designed for, rad (None: G8's 57 degrees); only the
        derived p depends on it.
    scale_to_rig : bool
        Put the motor's move weight and filter noise on the rig's scale (rule 3; default).
        False: the tuning's values as they are on any rig, the design before issue 21
        (what the shipped studies were run with).
    loop : LoopDesign, optional
        The loop the designer believes (:class:`studies.loop_design.LoopDesign`: a
        ``LoopOptions`` and the continuous predictor): its delay, the rig's amplifier lags
        and slew rates, the sensor's high-pass, the converters' quantization and noise
        enter the design (docs/controller.md, "The loop-aware design"). None (default):
        an ideal loop; an ideal loop and rig give the same controller either way.
    **options
        Any other :class:`mpc.LinearMPC` argument (``du_min``, ``y_max``, ``solver``,
        ``terminal_weight``, ...); given ones override the derived ones (``estimator``
        replaces the Kalman filter).

    Returns
    -------
    LinearMPC
        With ``design``, the :class:`~studies.mpc_design.MPCDesign` it was built with.

    Raises
    ------
    InputError
        Naming ``p``, ``m`` or ``set_point`` for a bad value.

    Notes
    -----
    On a rig without a film (docs/controller.md, "Rigs without films") the MPC keeps both
    inputs and both outputs, as the plants do. Without a vibration sensor v_oc's place in
    the cost is the predicted tip deflection (rule 3), which the filter does not use; with a
    film sensor but no actuator, v_p has no effect and is dropped (rule 4). An explicit
    ``terminal_weight`` is used as given, and its error raised if the tail cannot be built.
    """
    from mpc.validation import check_integer
    from studies import mpc_design as rules

    rig = _check_rig(rig)
    tune = _tuning(tuning)
    m = check_integer("m", m, minimum=1)
    if p is not None:
        p = check_integer("p", p, minimum=1)
        if m > p:
            raise InputError(f"m: must not exceed p = {p}, got {m}")
    theta = rules.DESIGN_SET_POINT if set_point is None else set_point
    if not (isinstance(theta, int | float) and math.isfinite(theta) and theta != 0.0):
        raise InputError(f"set_point: must be a finite non-zero angle in rad, got {set_point!r}")

    # Rule 3. The vibration the cost prices (G6): measured, or the predictor's tip deflection.
    tip_row = rules.vibration_output(rig, model)
    if tip_row is not None:
        model = _replace_matrices(model, C=_with_row(model.C, 1, tip_row))
    derived = _mpc_settings(rig, model, tune)
    if loop is not None:  # the loop's known imperfections (studies.loop_design)
        model, derived = loop_design_settings(loop, rig, model, derived)
        n_x = int(np.asarray(model.A).shape[0])
        if tip_row is not None and n_x > tip_row.size:
            # Rule 3 on the loop's predictor: it was rebuilt from the continuous model, its
            # added states (delay, lags, high-pass) appended, and none moves the tip.
            row = np.concatenate([tip_row, np.zeros(n_x - tip_row.size)])
            model = _replace_matrices(model, C=_with_row(model.C, 1, row))
    est_options = derived.pop("estimator_options")
    if tip_row is not None:
        tip_scale = tune.tip_scale_fraction * rig.beam.length  # m of tip deflection
        derived["output_scale"][1] = tip_scale
        est_options["measurement_noise_std"][1] = rules.UNMEASURED_NOISE_FACTOR * tip_scale

    # Rule 4. Inputs that cannot move an output leave the prediction (and the tail).
    dropped = rules.inputs_without_effect(model, derived["input_scale"], derived["output_scale"])
    if dropped:
        B = np.array(model.B, dtype=float)
        B[:, dropped] = 0.0
        model = _replace_matrices(model, B=B)

    # Rule 5. Weights on the rig's own scales (G6): the motor's move weight and the filter's
    # motor noise levels on its own voltage scale (studies.mpc_design.rigid_input_scale).
    factor = rules.move_weight_factor(rig) if scale_to_rig else 1.0
    for key in ("input_noise_std", "input_disturbance_noise_std"):
        noise = np.array(est_options[key], dtype=float)
        noise[0] /= factor  # exactly unchanged on the paper's rig (factor 1)
        est_options[key] = noise
    if move_weights is None:
        weights_u: Any = np.array(_move_weights(rig, tune), dtype=float)
        weights_u[0] *= factor
        weights_u = tuple(float(w) for w in weights_u)
    else:
        weights_u = move_weights
    n_y = len(derived["output_scale"])
    weights_y = np.ones(n_y) if output_weights is None else output_weights

    # Rule 2. The horizon (G5).
    if p is None:
        hub = rig.first_order_hub
        torque = float(hub.torque_constant or 0.0) * min(
            rig.amplifier.motor_voltage_max, -rig.amplifier.motor_voltage_min
        )
        move = rules.time_optimal_move(
            abs(theta), rig.rigid_inertia, hub.friction, torque
        ) + rules.linear_hub_settling_time(
            model,
            derived["input_scale"],
            derived["output_scale"],
            np.broadcast_to(np.asarray(weights_y, dtype=float), (n_y,)),
            np.broadcast_to(np.asarray(weights_u, dtype=float), (len(derived["input_scale"]),)),
        )
        p, settling, rule = rules.design_horizon(
            rules.hub_lag_settling_time(rig), move, float(model.Ts), m
        )
    else:
        settling, rule = math.nan, "given"

    # Rule 6. The terminal cost where it is well defined.
    given_terminal = "terminal_weight" in options
    tail = tune.terminal_weight if tip_row is None else tune.unmeasured_terminal_weight
    terminal_weight = float(options.pop("terminal_weight", tail))
    kwargs: dict[str, Any] = {**derived, "terminal_weight": terminal_weight, **options}
    if "estimator" not in options:
        kwargs["estimator"] = KalmanEstimator(model, **est_options)
    weights = {"output_weights": output_weights, "move_weights": weights_u}
    note = ""
    if given_terminal:
        note = "given"
    elif tip_row is not None and tail != tune.terminal_weight:
        note = "the tuning's weight for a rig that measures no vibration"
    try:
        controller = LinearMPC(model, p, m, **weights, **kwargs)
    except MPCError as err:
        if given_terminal or terminal_weight == 0.0 or not str(err).startswith("terminal_weight"):
            raise
        # The tail's steady state is not unique (more inputs with an effect than outputs
        # that read something, or a transmission zero at z = 1): the paper's cost (35).
        note = "no terminal cost: " + str(err).removeprefix("terminal_weight: ")
        terminal_weight = kwargs["terminal_weight"] = 0.0
        controller = LinearMPC(model, p, m, **weights, **kwargs)
    names = tuple(getattr(model, "input_names", ()) or rig.input_names)
    controller.design = rules.MPCDesign(
        p=int(p),
        m=int(m),
        hub_settling_time=float(settling),
        horizon_rule=rule,
        output_weights=tuple(float(w) for w in controller.problem.output_weights),
        move_weights=tuple(float(w) for w in controller.problem.move_weights),
        move_weight_factor=float(factor),
        terminal_weight=float(terminal_weight),
        terminal_note=note,
        vibration_output="measured" if tip_row is None else "predicted tip deflection",
        dropped_inputs=tuple(names[j] for j in dropped),
    )
    return controller


def _with_row(C: Any, index: int, row: np.ndarray) -> np.ndarray:
    """``C`` with row ``index`` replaced by ``row``."""
    out = np.array(C, dtype=float)
    out[index] = row
    return out


def _replace_matrices(model: Any, **matrices: np.ndarray) -> Any:
    """A copy of a ``DiscreteModel`` with some of A, B, C replaced (names kept)."""
    from reduced_model.discrete import DiscreteModel

    get = {k: np.asarray(getattr(model, k), dtype=float) for k in ("A", "B", "C", "D")}
    get.update(matrices)
    return DiscreteModel(
        get["A"],
        get["B"],
        get["C"],
        get["D"],
        float(model.Ts),
        state_names=tuple(getattr(model, "state_names", ())),
        input_names=tuple(getattr(model, "input_names", ())),
        output_names=tuple(getattr(model, "output_names", ())),
    )


def _move_weights(rig: RigSpec, tune: MPCTuning) -> tuple[float, ...]:
    """The tuning's (v_m, v_p) move weights, v_p's for every array actuator too."""
    return (*tune.move_weights, *([tune.move_weights[1]] * len(rig.actuators)))


def make_pi(rig: RigSpec, Ts: float, **options: Any) -> PIController:
    """The PI baseline: symmetric optimum on the rig's rigid-body hub dynamics.

    ``v_theta / v_m = K / (s (tau s + 1))`` with ``K = k_theta k_u / B_m`` and
    ``tau = J / B_m``, ``J = rig.rigid_inertia`` (hub, undeformed beam, tip mass, at the hub
    radius); limits of the motor amplifier (G8). With a motor (``rig.motor``, docs/modeling.md
    M1) k_u, B_m and J are its equivalent first-order hub's (``rig.first_order_hub``: the
    derived k_u, B_m plus the back-EMF damping, the reflected rotor inertia).

    Parameters
    ----------
    rig : RigSpec
        What the designer believes the rig is.
    Ts : float
        Sample time, s.
    **options
        Other :class:`mpc.PIController` arguments (``a`` for the symmetric-optimum ratio,
        ``u_min``, ``u_max``, indices); given ones override the derived ones.

    Raises
    ------
    InputError
        Naming ``hub.friction`` for a rig without viscous friction (``friction = 0``): the
        design needs the lag J / B_m, and no PI stabilises a frictionless hub.
    """
    rig = _check_rig(rig)
    hub = rig.first_order_hub  # M1: a motor's derived values
    if hub.friction == 0.0:
        # The symmetric optimum tunes on the lag tau = J / B_m; a frictionless hub is the
        # double integrator k_theta k_u / (J s^2), which no PI stabilises (J s^3 + k Kp s +
        # k Ki has no s^2 term). The PD baseline (make_pd) needs no viscous friction.
        raise InputError(
            f"hub.friction: the PI baseline's symmetric-optimum design needs viscous "
            f"friction B_m > 0 N m s/rad (a PI cannot stabilise the frictionless hub "
            f"k_theta k_u / (J s^2)), got {hub.friction!r}; give the rig's viscous friction, "
            'or use the PD baseline (controller.kind = "pd"; the paper job: --baselines pd)'
        )
    K = hub.encoder_gain * float(hub.torque_constant or 0.0) / hub.friction
    tau = rig.rigid_inertia / hub.friction
    return PIController.symmetric_optimum(K, tau, Ts, **_single_loop_options(rig, options))


def _single_loop_options(rig: RigSpec, options: dict[str, Any]) -> dict[str, Any]:
    """A baseline's channels and limits from the rig (v_theta to v_m, the motor
    amplifier's limits, G8; the rig's inputs and outputs, the arrays' included, issue 20),
    then the caller's ``options`` over them."""
    amp = rig.amplifier
    return {
        "u_min": amp.motor_voltage_min,
        "u_max": amp.motor_voltage_max,
        "nu": len(rig.input_names),
        "ny": len(rig.output_names),
        **options,
    }


def make_pd(
    rig: RigSpec,
    Ts: float,
    *,
    bandwidth_ratio: float = PD_BANDWIDTH_RATIO,
    damping: float = PD_DAMPING,
    **options: Any,
) -> PDController:
    """The PD baseline on the hub angle, placed on the rig's rigid-body poles (mpc.pd).

    ``omega_c = bandwidth_ratio * omega_1`` with ``omega_1`` the beam's first clamped mode
    (the exact stepped-beam frequency: the films' sections and the tip body included);
    ``kp``, ``kd`` put ``J s^2 + (B + K kd) s + K kp`` at ``omega_c`` and ``damping``,
    with ``K = k_theta k_u``, J the rig's rigid inertia and B its viscous friction (a
    motor's first-order equivalent, M1). No viscous friction is needed (B = 0 is valid),
    unlike the PI's symmetric optimum.

    Parameters
    ----------
    rig : RigSpec
        What the designer believes the rig is.
    Ts : float
        Sample time, s.
    bandwidth_ratio : float
        ``omega_c / omega_1`` (> 0).
    damping : float
        The rigid loop's damping ratio (> 0).
    **options
        Other :class:`mpc.PDController` arguments (``omega_f``, ``u_min``, ``u_max``,
        indices); given ones override the derived ones.
    """
    from mpc import pd_pole_placement
    from mpc.validation import as_positive_float, input_error
    from reduced_model import SteppedBeam

    rig = _check_rig(rig)
    ratio = as_positive_float("bandwidth_ratio", bandwidth_ratio, error=input_error)
    zeta = as_positive_float("damping", damping, error=input_error)
    Ts = as_positive_float("Ts", Ts, error=input_error)
    hub = rig.first_order_hub
    omega_1 = float(SteppedBeam.from_rig(rig).frequencies(1, hub="clamped")[0])
    omega_c = ratio * omega_1
    K = hub.encoder_gain * float(hub.torque_constant or 0.0)
    kp, kd = pd_pole_placement(K, rig.rigid_inertia, hub.friction, omega_c, zeta)
    omega_f = min(PD_FILTER_RATIO * omega_c, math.pi / (2.0 * Ts))
    return PDController(kp, kd, Ts, **_single_loop_options(rig, {"omega_f": omega_f, **options}))
