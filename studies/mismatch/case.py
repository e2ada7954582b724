"""One case of a mismatch study: a pure function of a plain, picklable configuration.

A case configuration is a run configuration of :mod:`studies.config` (keys and defaults:
:data:`DEFAULT_CASE`, the same dict as :data:`studies.config.DEFAULT_CONFIG`); its identity
:func:`case_id` is the hash of its normal form, so ``0`` and ``0.0``, an omitted key and its
default, a zero parameter error and none are the same case.

:func:`run_case` builds the truth, the predictor and the controller
(:func:`studies.build.build_run`, :func:`studies.build.make_plant`), runs the closed loop
and returns a JSON-ready dict with the metrics and a status: ``"ok"``, ``"unstable"``
(the divergence criteria below) or ``"failed"`` (the plant or controller raised).

Instability criteria (bounded-time; the run is stopped as soon as one holds):

1. a non-finite signal;
2. ``|theta - theta_ref| > 2 |theta_ref| + 0.5 rad`` (the hub ran away);
3. ``|w(L)| > 0.3 L`` (far outside the small-deflection regime any predictor assumes);

and, on a completed run, 4. a growing oscillation: the RMS tip deflection over the last
second exceeds 1.5 times that of the second before and 1 mm; 5. a sustained oscillation
(a limit cycle the amplifier limits hold up): the RMS tip deflection over the last second
exceeds 1 % of L and at least 0.8 times that of the second before. Each RMS is about the
window's mean, so a static deflection (gravity's sag) is not taken for an oscillation;
6. a sustained input oscillation (a limit cycle of the actuators, which can hold the tip
below criterion 5's 1 % of L: a predictor that believes the hub twice as heavy keeps v_m
switching between +-50 V with a 2 mm tip oscillation): over the last second a command
channel spans at least half its amplifier range (``ACTUATOR_CYCLE_SPAN``) and crosses its
window mean at least ``ACTUATOR_CYCLE_CROSSINGS`` times (a held or saturated input, such
as the torque that holds the arm against gravity, does not cross it).
For comparison, the slowest-decaying mode of the paper's rig with the hub free loses 61 %
of its amplitude per second (eigenvalue -0.95 +/- 11.2j rad/s), so a stable loop is far
from criterion 5.
"""

from __future__ import annotations

import math
import os
import tempfile
import time
import traceback
from collections.abc import Mapping
from typing import Any

import numpy as np

from fem_plant.rig import AmplifierLimits
from studies.build import BuiltRun, build_run, quintic_reference, simulate_run
from studies.config import DEFAULT_CONFIG, PARAMETER_ERRORS, config_id, normalise_config
from studies.metrics import positioning_metrics
from studies.trajectory import Trajectory

__all__ = [
    "DEFAULT_CASE",
    "PARAMETER_ERRORS",
    "SHAPE_INTERVAL",
    "build_case",
    "case_id",
    "execute_case",
    "quintic_reference",
    "run_case",
]

#: Every key a case has, with its default: :data:`studies.config.DEFAULT_CONFIG`.
DEFAULT_CASE = DEFAULT_CONFIG

#: Criterion 6: the fraction of a channel's amplifier range its command must span over the
#: last second, and how often it must cross its mean there (4 crossings: 2 periods, 2 Hz).
ACTUATOR_CYCLE_SPAN = 0.5
ACTUATOR_CYCLE_CROSSINGS = 4
#: How often a saved FEM case records its beam shape, s (for drawing the beam in a
#: summary recording; 50 frames per second of simulated time).
SHAPE_INTERVAL = 0.02


def case_id(config: Mapping[str, Any]) -> str:
    """Identity of a case: 12 hex digits of the SHA-1 of its normal form's canonical JSON."""
    return config_id(normalise_config(config, check_memory=False))


def build_case(config: Mapping[str, Any]) -> BuiltRun:
    """Build (without running) a case: :func:`studies.build.build_run`.

    Raises :class:`~fem_plant.errors.InputError` naming the configuration key for anything
    invalid. Read ``built.truth``, ``built.controller``, ... (or ``built["truth"]``).
    """
    return build_run(config)


def _divergence_monitor(theta_ref: float, beam_length: float) -> Any:
    theta_bound = 2.0 * abs(theta_ref) + 0.5
    tip_bound = 0.3 * beam_length

    def monitor(signals: dict[str, float]) -> str | None:
        theta, tip = signals["theta"], signals["tip_deflection"]
        if not (math.isfinite(theta) and math.isfinite(tip)):
            return "diverged: non-finite signal"
        if abs(theta - theta_ref) > theta_bound:
            return f"diverged: |theta - theta_ref| = {abs(theta - theta_ref):.3g} rad"
        if abs(tip) > tip_bound:
            return f"diverged: |w(L)| = {abs(tip):.3g} m > 0.3 L"
        return None

    return monitor


def _oscillation_verdict(
    traj: Trajectory, beam_length: float, amplifier: AmplifierLimits
) -> str | None:
    """Criteria 4 to 6 on a completed run: a growing or a sustained oscillation of the tip,
    or a sustained oscillation of the inputs.

    The RMS is taken about each window's mean: a static deflection (gravity's sag,
    docs/modeling.md I5) is not an oscillation; without one the mean is about 0.
    """
    t, tip = traj.time, traj.tip_deflection
    if t[-1] < 2.0:
        return None
    last = tip[t > t[-1] - 1.0]
    before = tip[(t > t[-1] - 2.0) & (t <= t[-1] - 1.0)]
    rms_last = float(np.std(last))
    rms_before = float(np.std(before))
    compared = (
        f"tip RMS {rms_last:.3g} m over the last second vs {rms_before:.3g} m the second before"
    )
    if rms_last > 1e-3 and rms_last > 1.5 * rms_before:
        return f"growing oscillation: {compared}"
    if rms_last > 0.01 * beam_length and rms_last >= 0.8 * rms_before:
        return f"sustained oscillation (limit cycle): {compared}"
    sample_t = traj.sample_time
    window = traj.command[sample_t > sample_t[-1] - 1.0]
    spans = np.asarray(amplifier.upper, dtype=float) - np.asarray(amplifier.lower, dtype=float)
    for j, name in enumerate(("v_m", "v_p")):
        u = window[:, j]
        swing = float(u.max() - u.min()) if u.size else 0.0
        if swing < ACTUATOR_CYCLE_SPAN * spans[j]:
            continue
        above = u > u.mean()
        crossings = int(np.count_nonzero(above[1:] != above[:-1]))
        if crossings >= ACTUATOR_CYCLE_CROSSINGS:
            return (
                f"sustained input oscillation (actuator limit cycle): {name} spans "
                f"{swing:.3g} V of its {spans[j]:.3g} V range over the last second and crosses "
                f"its mean {crossings} times"
            )
    return None


def run_case(
    config: Mapping[str, Any],
    *,
    return_trajectory: bool = False,
    shape_interval: float | None = None,
) -> Any:
    """Run one case.

    Parameters
    ----------
    config : mapping
        A case configuration (complete, or partial: omitted keys take :data:`DEFAULT_CASE`).
    return_trajectory : bool
        Also return the :class:`Trajectory` (for reports and recordings).
    shape_interval : float, optional
        Record beam shapes this often (FEM only), s.

    Returns
    -------
    dict or (dict, Trajectory)
        ``case_id``, ``config`` (the normal form), ``status`` (``ok`` / ``unstable`` /
        ``failed``), ``reason`` (None when ok), ``metrics``
        (:func:`studies.metrics.positioning_metrics`; None when the run produced no
        samples), ``wall_time_s``.
    """
    t0 = time.perf_counter()
    built = build_case(config)
    config = built.config
    cid = config_id(config)
    truth = built.truth
    traj = simulate_run(  # the configuration's duration, Ts, reference, loop, noise seed
        built,
        abort=_divergence_monitor(built.theta_ref, truth.beam.length),
        shape_interval=shape_interval if config["plant"] == "fem" else None,
        meta={"case_id": cid},
    )
    status, reason = "ok", None
    if traj.error is not None:
        status = "unstable" if "diverged" in traj.error else "failed"
        reason = traj.error
    else:
        verdict = _oscillation_verdict(traj, truth.beam.length, truth.amplifier)
        if verdict:
            status, reason = "unstable", verdict
    metrics = None
    if traj.time.size >= 2:
        metrics = positioning_metrics(traj, built.theta_ref, truth.amplifier)
    result = {
        "case_id": cid,
        "config": config,
        "status": status,
        "reason": reason,
        "metrics": metrics,
        "wall_time_s": time.perf_counter() - t0,
    }
    return (result, traj) if return_trajectory else result


def trajectory_bytes(traj: Trajectory) -> bytes:
    """A trajectory as the bytes of its :meth:`Trajectory.save` file (``.npz``)."""
    with tempfile.TemporaryDirectory(prefix="flexlink-traj-") as tmp:
        path = traj.save(os.path.join(tmp, "case.npz"))
        return path.read_bytes()


def execute_case(
    config: Mapping[str, Any], *, save_trajectory: bool = True
) -> tuple[dict[str, Any], bytes | None, str | None]:
    """The runner's unit of work: :func:`run_case`, never raising, the trajectory as bytes.

    What a worker (a local process or a Dask worker on another machine) sends back, so the
    writer needs no shared filesystem: the result dict, the trajectory's ``.npz`` bytes
    (None when not saved or not produced; FEM cases record beam shapes every
    :data:`SHAPE_INTERVAL`), and the traceback of an exception (None when none). An
    exception in the case becomes a ``failed`` result naming it.
    """
    t0 = time.perf_counter()
    try:
        result, traj = run_case(
            config,
            return_trajectory=True,
            shape_interval=SHAPE_INTERVAL if save_trajectory else None,
        )
    except Exception as exc:
        try:
            normal = normalise_config(config, check_memory=False)
            cid = config_id(normal)
        except Exception:
            normal, cid = dict(config), config_id(config)
        result = {
            "case_id": cid,
            "config": normal,
            "status": "failed",
            "reason": f"{type(exc).__name__}: {exc}",
            "metrics": None,
            "wall_time_s": time.perf_counter() - t0,
        }
        return result, None, traceback.format_exc(limit=12)
    blob = trajectory_bytes(traj) if save_trajectory and traj.time.size >= 1 else None
    return result, blob, None
