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

from typing import Any

import numpy as np

from fem_plant.errors import InputTypeError
from fem_plant.rig import RigSpec
from mpc import KalmanEstimator, LinearMPC, PIController
from mpc.defaults import HORIZON_M, HORIZON_P

__all__ = ["make_mpc", "make_pi"]

#: Move-suppression weights on scaled moves (v_m, v_p), G6: by the robust-decay criterion
#: (docs/controller.md, "Defaults that hold under plant mismatch"), like the noise levels below.
MOVE_WEIGHTS = (0.3, 0.55)
#: The v_oc scale as a fraction of the sensor's peak reading in the predictor's response to
#: a full motor-voltage step from rest (0.0777 V on the paper's rig, so 0.0284 V): with unit
#: output weights (the paper's W_y) this is the vibration weight the criterion chose.
V_OC_SCALE_FRACTION = 0.365
#: Encoder measurement noise std, rad of hub angle (times k_theta in V): 0.25 mrad.
ENCODER_NOISE_RAD = 2.5e-4
#: Sensor measurement noise std, fraction of the v_oc scale (1 %).
SENSOR_NOISE_FRACTION = 0.01
#: White noise on the inputs (process noise through B), fraction of each amplifier span.
INPUT_NOISE_FRACTION = 0.045
#: Noise driving the v_m input integrator, fraction of the motor amplifier span per sample
#: (0.5 %, 0.5 V on the paper's rig).
INPUT_DISTURBANCE_FRACTION = 0.005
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
    u = np.array([rig.amplifier.motor_voltage_max, 0.0])
    x = np.zeros(A.shape[0])
    peak = 0.0
    for _ in range(max(1, round(duration / float(model.Ts)))):
        x = A @ x + B @ u
        peak = max(peak, abs(float(C[1] @ x)))
    return peak


def _mpc_settings(rig: RigSpec, model: Any) -> dict[str, Any]:
    """The rig-derived keyword arguments of :class:`mpc.LinearMPC` and its estimator.

    Returns a dict with ``u_min``, ``u_max``, ``input_scale``, ``output_scale`` (V) and
    ``estimator_options`` (the :class:`mpc.KalmanEstimator` noise levels, V).
    """
    amp = rig.amplifier
    span = amp.upper - amp.lower
    k_theta = rig.hub.encoder_gain
    v_oc_scale = V_OC_SCALE_FRACTION * _peak_sensor_reading(model, rig)
    output_scale = np.array([k_theta * 1.0, v_oc_scale])  # one radian on the encoder (G8)
    return {
        "u_min": amp.lower,
        "u_max": amp.upper,
        "input_scale": span,
        "output_scale": output_scale,
        "estimator_options": {
            "measurement_noise_std": np.array(
                [k_theta * ENCODER_NOISE_RAD, SENSOR_NOISE_FRACTION * v_oc_scale]
            ),
            "input_noise_std": INPUT_NOISE_FRACTION * span,
            "input_disturbance_noise_std": INPUT_DISTURBANCE_FRACTION * span,
            **DISTURBANCES,
        },
    }


def make_mpc(
    rig: RigSpec,
    model: Any,
    *,
    p: int = HORIZON_P,
    m: int = HORIZON_M,
    output_weights: Any = None,
    move_weights: Any = None,
    **options: Any,
) -> LinearMPC:
    """The paper's MPC on ``model`` with every rig-derived setting from ``rig``.

    Parameters
    ----------
    rig : RigSpec
        What the designer believes the rig is (the predictor's rig).
    model : DiscreteModel
        The discrete predictor, inputs [v_m, v_p] V, outputs [v_theta, v_oc] V, e.g.
        ``AssumedModesModel(rig, 1).discretize(0.01)``.
    p, m : int
        Horizons, steps (the paper: 70, 5).
    output_weights, move_weights : array_like, optional
        W_y (2,) and W_du (2,) on scaled variables (None: 1 and :data:`MOVE_WEIGHTS`).
    **options
        Any other :class:`mpc.LinearMPC` argument (``du_min``, ``y_max``, ``solver``, ...);
        given ones override the derived ones (``estimator`` replaces the Kalman filter).

    Returns
    -------
    LinearMPC
    """
    rig = _check_rig(rig)
    derived = _mpc_settings(rig, model)
    est_options = derived.pop("estimator_options")
    kwargs: dict[str, Any] = {**derived, **options}
    if "estimator" not in options:
        kwargs["estimator"] = KalmanEstimator(model, **est_options)
    return LinearMPC(
        model,
        p,
        m,
        output_weights=output_weights,
        move_weights=MOVE_WEIGHTS if move_weights is None else move_weights,
        **kwargs,
    )


def make_pi(rig: RigSpec, Ts: float, **options: Any) -> PIController:
    """The PI baseline: symmetric optimum on the rig's rigid-body hub dynamics.

    ``v_theta / v_m = K / (s (tau s + 1))`` with ``K = k_theta k_u / B_m`` and
    ``tau = J / B_m``, ``J = rig.rigid_inertia`` (hub, undeformed beam, tip mass, at the hub
    radius); limits of the motor amplifier (G8).

    Parameters
    ----------
    rig : RigSpec
        What the designer believes the rig is.
    Ts : float
        Sample time, s.
    **options
        Other :class:`mpc.PIController` arguments (``a`` for the symmetric-optimum ratio,
        ``u_min``, ``u_max``, indices); given ones override the derived ones.
    """
    rig = _check_rig(rig)
    hub, amp = rig.hub, rig.amplifier
    K = hub.encoder_gain * hub.torque_constant / hub.friction
    tau = rig.rigid_inertia / hub.friction
    kwargs = {"u_min": amp.motor_voltage_min, "u_max": amp.motor_voltage_max, **options}
    return PIController.symmetric_optimum(K, tau, Ts, **kwargs)
