"""Every default of the controllers in one place (MODELING.md G5, G6, G8).

The paper gives p, m, the input limits and unit output weights; it does not give the move
suppression, the scale factors, the estimator covariances or the PI gains (G6). The values
here were chosen as documented next to each one and in ``docs/controller.md``; they are
tuned for the paper's rig (``RigSpec.paper()``, 1-mode predictor, Ts = 0.01 s) and are
only defaults, every one is a constructor argument.
"""

from __future__ import annotations

__all__ = [
    "EPS_ABS",
    "HORIZON_M",
    "HORIZON_P",
    "INPUT_SCALE",
    "KF_INPUT_DISTURBANCE_NOISE_STD",
    "KF_INPUT_NOISE_STD",
    "KF_MEASUREMENT_NOISE_STD",
    "KF_OUTPUT_DISTURBANCE_NOISE_STD",
    "KF_STATE_NOISE_STD",
    "MAX_ITER",
    "MOVE_WEIGHTS",
    "OUTPUT_SCALE",
    "OUTPUT_WEIGHTS",
    "PI_KI",
    "PI_KP",
    "PI_SO_RATIO",
    "SOFT_WEIGHT",
    "U_MAX",
    "U_MIN",
]

#: Prediction horizon, steps. The paper's p = 70; at Ts = 0.01 s (G5) 0.7 s, about the
#: hub's 95 % settling time.
HORIZON_P = 70
#: Control (move) horizon, steps; the paper's m = 5.
HORIZON_M = 5

#: Input limits (v_m, v_p), V (G8, the paper's Section III).
U_MIN = (-50.0, -200.0)
U_MAX = (50.0, 200.0)

#: Input scale factors (v_m, v_p), V: the input spans (MATLAB's ScaleFactor
#: recommendation), so a move weight of 1 prices a full-span move like a unit output error.
INPUT_SCALE = (100.0, 400.0)
#: Output scale factors (v_theta, v_oc), V. v_theta: the set point, 0.3958 V (G8); v_oc:
#: 0.03 V, about the largest sensor reading of the beam's bending in a full-speed 57 degree
#: move (0.024 V measured on the 4-mode linear plant). With unit output weights an error of
#: one scale unit in either output then costs the same. Chosen from a sweep of 0.003 to
#: 0.05 V on the paper scenario (docs/controller.md): smaller values trade hub speed for
#: peak deflection and made the hub overshoot; 0.03 gave no overshoot and the smallest
#: residual vibration.
OUTPUT_SCALE = (0.3958, 0.03)

#: Output weights on scaled outputs, every output: the paper's unit diagonal W_y (36).
OUTPUT_WEIGHTS = 1.0
#: Move-suppression weights on scaled moves (v_m, v_p). From the same sweep: 0.1 to 1 on
#: either input changes the paper scenario little; a piezo weight of 0.03 lets the piezo
#: loop react to the unmodelled modes 2 to 4 in v_oc and destabilised it, so 0.3 keeps a
#: factor of 10 margin.
MOVE_WEIGHTS = (0.3, 0.3)

#: Penalty on the soft-output-bound slack (scaled output units): quadratic weight; the
#: linear weight is the same number, which makes the penalty exact for moderate
#: multipliers (a feasible output bound is met exactly).
SOFT_WEIGHT = 1.0e5

#: ProxSuite absolute tolerance (scaled units). Measured first-move error against quadprog
#: over the paper scenario: 1.8e-6 at 1e-6, 1.5e-8 at 1e-8, 1.1e-9 at 1e-9 (fractions of
#: the input span); 1e-9 costs no more time than 1e-6 and sits 1000x below the 1e-6 target.
EPS_ABS = 1.0e-9
#: ProxSuite iteration limit per solve.
MAX_ITER = 1000

#: Kalman filter: measurement noise std (v_theta, v_oc), V. v_theta: 1 mV (about 2.5 mrad
#: on the encoder). v_oc: 10 mV, a third of its scale, so the 1-mode filter does not chase
#: the modes 2 to 4 the sensor also sees; 3 and 30 mV gave similar results.
KF_MEASUREMENT_NOISE_STD = (1.0e-3, 1.0e-2)
#: Kalman filter: white noise on the inputs (v_m, v_p), V: 1 % of the input spans.
KF_INPUT_NOISE_STD = (1.0, 4.0)
#: Kalman filter: noise driving the output integrators (v_theta, v_oc), V per sample:
#: 1 mV (v_theta gets none on the paper's model, see KalmanEstimator).
KF_OUTPUT_DISTURBANCE_NOISE_STD = (1.0e-3, 1.0e-3)
#: Kalman filter: noise driving the input integrators (v_m, v_p), V per sample: 0.1 V
#: (0.1 % of the v_m span). On a +2 V amplifier offset the hub-angle error is below 1e-4
#: rad 4 s after the move starts; 0.01 V took more than 6 s; the paper scenario is the same
#: for 0.01 to 0.1 V.
KF_INPUT_DISTURBANCE_NOISE_STD = (0.1, 0.1)
#: Kalman filter: small white noise on every model state (keeps the Riccati equation
#: well posed; states in rad, m-like modal units, and their rates).
KF_STATE_NOISE_STD = 1.0e-6

#: Symmetric-optimum ratio a of the PI tuning (mpc.pi): a = 1 + sqrt(2) gives a 45 degree
#: phase margin on the rigid-beam hub dynamics.
PI_SO_RATIO = 1.0 + 2.0**0.5
# The paper's hub with the beam taken rigid (Tables II, III): J = J_h + rho A L^3 / 3,
# v_theta / v_m = K / (s (tau s + 1)) with K = k_theta k_u / B_m, tau = J / B_m.
_J = 0.14 + 2700.0 * 0.035 * 0.0019 * 1.0**3 / 3.0  # kg m^2
_K = 0.3979 * 0.06 / 0.95  # V/(V s)
_TAU = _J / 0.95  # s
#: PI proportional gain on v_theta -> v_m, V/V: symmetric optimum kp = 1 / (a K tau)
#: (78.35 V/V for the paper's rig; ``PIController.symmetric_optimum(rig)`` recomputes it).
PI_KP = 1.0 / (PI_SO_RATIO * _K * _TAU)
#: PI integral gain, V/(V s): ki = kp / (a^2 tau) (63.90 V/(V s) for the paper's rig).
PI_KI = PI_KP / (PI_SO_RATIO**2 * _TAU)
