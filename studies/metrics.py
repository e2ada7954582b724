"""Metrics of a positioning manoeuvre: one function, used by every study.

Definitions (theta_ref the set point, rad; "band" the 2 % band ``|theta - theta_ref| <=
0.02 |theta_ref|``; the final window is the last ``window`` seconds of the run):

* ``rise_time_s``: from the first time theta reaches 10 % of theta_ref to the first time
  it reaches 90 % (NaN if it never does).
* ``settling_time_s``: the earliest time after which theta stays inside the band to the
  end of the run (NaN if it is outside at the end).
* ``overshoot_percent``: largest excursion beyond theta_ref in the direction of the move,
  in % of |theta_ref| (0 if none).
* ``steady_state_error_rad``: mean of theta - theta_ref over the final window (signed).
* ``peak_tip_deflection_m``, ``rms_tip_deflection_m``: max |w(L)| and RMS over the run.
* ``residual_vibration_m``: RMS of w(L) over the final window (1 s by default).
* ``residual_oscillation_m``: RMS of w(L) about its mean over the final window: the
  vibration without a static deflection (gravity's sag, docs/modeling.md I5, counts in
  ``residual_vibration_m`` but is not an oscillation); equal to it when the mean is 0.
* ``peak_v_m_V``, ``peak_v_p_V``: max |command|; ``effort_v_m_V2s``, ``effort_v_p_V2s``:
  ``sum u^2 Ts`` (the integral of the squared held input).
* ``bound_violations``: command samples outside the amplifier limits by more than 1e-9 V
  (the controller must produce none); ``clip_count``: plant steps that clipped.
* ``qp_time_median_us``, ``qp_time_p99_us``, ``qp_time_max_us``: QP solve time (NaN for
  controllers without one); ``solver_failures``: samples whose QP did not solve.
* ``v_oc_prediction_mean_V``, ``v_oc_prediction_rms_V``: the MPC's one-step-ahead
  sensor-voltage prediction error ``v_oc_hat(t_{k+1} | t_k) - v_oc(t_{k+1})`` over the
  run: its mean (a wrong static gain from v_p to v_oc shows as a bias while v_p is held)
  and its RMS (NaN for controllers without predictions). One step only: it is the one
  horizon step whose input is the input then applied, so its error is the model's alone;
  further steps also carry the difference between the plan and the later moves.
* ``completed``: the run reached its duration (no plant or controller failure).
"""

from __future__ import annotations

import math

import numpy as np

from fem_plant.errors import InputError
from fem_plant.rig import AmplifierLimits
from studies.trajectory import Trajectory

__all__ = ["METRIC_UNITS", "positioning_metrics"]

#: Metric name -> unit, in the order reports list them.
METRIC_UNITS: dict[str, str] = {
    "rise_time_s": "s",
    "settling_time_s": "s",
    "overshoot_percent": "%",
    "steady_state_error_rad": "rad",
    "peak_tip_deflection_m": "m",
    "rms_tip_deflection_m": "m",
    "residual_vibration_m": "m",
    "residual_oscillation_m": "m",
    "peak_v_m_V": "V",
    "peak_v_p_V": "V",
    "effort_v_m_V2s": "V^2 s",
    "effort_v_p_V2s": "V^2 s",
    "bound_violations": "count",
    "clip_count": "count",
    "qp_time_median_us": "us",
    "qp_time_p99_us": "us",
    "qp_time_max_us": "us",
    "solver_failures": "count",
    "v_oc_prediction_mean_V": "V",
    "v_oc_prediction_rms_V": "V",
    "completed": "bool",
}


def _first_crossing(t: np.ndarray, x: np.ndarray, level: float) -> float:
    """First time x reaches level (x rising), linearly interpolated; NaN if never."""
    above = np.nonzero(x >= level)[0]
    if above.size == 0:
        return math.nan
    i = int(above[0])
    if i == 0:
        return float(t[0])
    x0, x1 = x[i - 1], x[i]
    return float(t[i - 1] + (level - x0) / (x1 - x0) * (t[i] - t[i - 1]))


def _v_oc_prediction_error(traj: Trajectory) -> np.ndarray:
    """One-step-ahead predicted minus measured v_oc, shape (K - 1,), V (empty without)."""
    pred = traj.predicted_outputs
    if pred is None or pred.shape[0] < 2:
        return np.zeros(0)
    return pred[:-1, 0, 1] - traj.measurement[1:, 1]


def positioning_metrics(
    traj: Trajectory,
    set_point: float,
    limits: AmplifierLimits,
    *,
    window: float = 1.0,
    band: float = 0.02,
) -> dict[str, float | int | bool]:
    """Metrics of a move of the hub angle to ``set_point``.

    Parameters
    ----------
    traj : Trajectory
        The run (``signals["theta"]``, ``signals["tip_deflection"]``, ``command``).
    set_point : float
        Target hub angle theta_ref, rad (non-zero).
    limits : AmplifierLimits
        The amplifier limits the commands are checked against (``rig.amplifier``).
    window : float, default 1.0
        Length of the final window for steady-state error and residual vibration, s.
    band : float, default 0.02
        Settling band as a fraction of |theta_ref|.

    Returns
    -------
    dict
        Keys and units in :data:`METRIC_UNITS`; see the module docstring.
    """
    if not (math.isfinite(set_point) and set_point != 0.0):
        raise InputError(f"set_point must be a finite non-zero angle in rad, got {set_point!r}")
    if not (math.isfinite(window) and window > 0):
        raise InputError(f"window must be positive in s, got {window!r}")
    if not (0.0 < band < 1.0):
        raise InputError(f"band must be in (0, 1), got {band!r}")
    t = traj.time
    if t.size < 2:
        raise InputError("traj: the run has no steps to measure")
    direction = math.copysign(1.0, set_point)
    theta = traj.theta * direction  # the move as a rise to |theta_ref|
    ref = abs(set_point)
    tip = traj.tip_deflection
    final = t >= t[-1] - window - 1e-12

    t10 = _first_crossing(t, theta, 0.1 * ref)
    t90 = _first_crossing(t, theta, 0.9 * ref)
    outside = np.nonzero(np.abs(theta - ref) > band * ref)[0]
    if outside.size == 0:
        settling = float(t[0])
    elif outside[-1] == t.size - 1:
        settling = math.nan
    else:
        settling = float(t[outside[-1] + 1])

    u = traj.command
    lo, hi = limits.lower, limits.upper
    violations = int(np.sum(np.any((u < lo - 1e-9) | (u > hi + 1e-9), axis=1))) if u.size else 0
    qp = traj.qp_solve_time_us
    if qp is not None and qp.size:
        qp_stats = (
            float(np.median(qp)),
            float(np.percentile(qp, 99)),
            float(np.max(qp)),
        )
    else:
        qp_stats = (math.nan, math.nan, math.nan)
    failures = int(np.sum(~traj.qp_solved)) if traj.qp_solved is not None else 0
    abs_u = np.abs(u) if u.size else np.zeros((1, 2))
    v_oc_error = _v_oc_prediction_error(traj)
    has_error = v_oc_error.size > 0
    return {
        "rise_time_s": t90 - t10,
        "settling_time_s": settling,
        "overshoot_percent": max(0.0, float(np.max(theta) - ref) / ref * 100.0),
        "steady_state_error_rad": float(np.mean(traj.theta[final]) - set_point),
        "peak_tip_deflection_m": float(np.max(np.abs(tip))),
        "rms_tip_deflection_m": float(np.sqrt(np.mean(tip**2))),
        "residual_vibration_m": float(np.sqrt(np.mean(tip[final] ** 2))),
        "residual_oscillation_m": float(np.std(tip[final])),
        "peak_v_m_V": float(np.max(abs_u[:, 0])),
        "peak_v_p_V": float(np.max(abs_u[:, 1])),
        "effort_v_m_V2s": float(np.sum(u[:, 0] ** 2) * traj.Ts) if u.size else 0.0,
        "effort_v_p_V2s": float(np.sum(u[:, 1] ** 2) * traj.Ts) if u.size else 0.0,
        "bound_violations": violations,
        "clip_count": int(traj.meta.get("clip_count", 0)),
        "qp_time_median_us": qp_stats[0],
        "qp_time_p99_us": qp_stats[1],
        "qp_time_max_us": qp_stats[2],
        "solver_failures": failures,
        "v_oc_prediction_mean_V": float(np.mean(v_oc_error)) if has_error else math.nan,
        "v_oc_prediction_rms_V": float(np.sqrt(np.mean(v_oc_error**2))) if has_error else math.nan,
        "completed": traj.completed,
    }
