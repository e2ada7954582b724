"""Every default of the controllers in :mod:`mpc`, none of them a number of a rig.

The controller package knows nothing of the rig (no ``RigSpec``, no rig numbers). Its
defaults are the paper's horizons and generic, dimensionless values on *scaled* variables
(``u / input_scale``, ``y / output_scale``), as MATLAB's MPC Toolbox has them: no input
bounds, unit scale factors, unit output weights. Everything the rig determines (input
limits, scale factors, noise levels, the PI's gains) is derived from a ``RigSpec`` in one
place, :mod:`studies.controllers` (``make_mpc``, ``make_pi``), with how each value follows
from the rig (docs/modeling.md G5, G6, G8; ``docs/controller.md``).
"""

from __future__ import annotations

__all__ = [
    "HORIZON_M",
    "HORIZON_P",
    "KF_INPUT_DISTURBANCE_NOISE",
    "KF_INPUT_NOISE",
    "KF_MEASUREMENT_NOISE",
    "KF_OUTPUT_DISTURBANCE_NOISE",
    "KF_STATE_NOISE_STD",
    "MEASUREMENT_LIMIT",
    "MOVE_WEIGHT",
    "OUTPUT_WEIGHT",
    "PI_SO_RATIO",
    "SOFT_WEIGHT",
]

#: Prediction horizon, steps: the paper's p = 70.
HORIZON_P = 70
#: Control (move) horizon, steps: the paper's m = 5.
HORIZON_M = 5

#: Output weight on scaled outputs, every output: the paper's unit diagonal W_y (36).
OUTPUT_WEIGHT = 1.0
#: Move-suppression weight on scaled moves, every input (MATLAB's default is 0.1; 0.3 is the
#: value chosen for the paper's problem, docs/controller.md, and generic enough: it prices a
#: move of 0.3 input scales per sample like one output scale of error).
MOVE_WEIGHT = 0.3
#: Penalty on the soft-output-bound slack (scaled output units): quadratic and linear
#: weight (MATLAB's ECR weight 1e5); the linear part makes the penalty exact for moderate
#: multipliers (a feasible output bound is met exactly).
SOFT_WEIGHT = 1.0e5

#: Largest plausible measurement, in output scales: a measured |y_j| beyond
#: ``MEASUREMENT_LIMIT * output_scale_j`` (or a non-finite one) is not used by the estimator.
MEASUREMENT_LIMIT = 1.0e3

#: Kalman filter defaults, in scaled units (fractions of the scale factors):
#: measurement noise std, per output scale.
KF_MEASUREMENT_NOISE = 1.0e-2
#: White noise on the inputs (process noise through B), per input scale.
KF_INPUT_NOISE = 1.0e-2
#: Noise driving each output integrator, per output scale and sample.
KF_OUTPUT_DISTURBANCE_NOISE = 1.0e-3
#: Noise driving each input integrator, per input scale and sample.
KF_INPUT_DISTURBANCE_NOISE = 1.0e-3
#: Small white noise on every model state (keeps the Riccati equation well posed; state
#: units).
KF_STATE_NOISE_STD = 1.0e-6

#: Symmetric-optimum ratio a of the PI tuning (mpc.pi): a = 1 + sqrt(2) gives a 45 degree
#: phase margin on an integrator-plus-lag plant.
PI_SO_RATIO = 1.0 + 2.0**0.5
