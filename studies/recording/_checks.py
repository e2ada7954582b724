"""Input checks: everything a recording cannot show faithfully is refused before writing."""

from __future__ import annotations

import socket
from collections.abc import Mapping
from urllib.parse import urlsplit

import numpy as np

from fem_plant.errors import InputError, InputTypeError
from mpc.validation import is_real
from studies.recording._runs import check_run_name
from studies.recording._writer import SERIES
from studies.trajectory import Trajectory

_URL_SCHEMES = ("rerun://", "rerun+http://", "rerun+https://")


def check_set_point(set_point: object) -> float | None:
    if set_point is None:
        return None
    if not (is_real(set_point) and np.isfinite(set_point)):
        raise InputError(f"set_point must be a finite angle in rad, got {set_point!r}")
    return float(set_point)  # type: ignore[arg-type]


def check_scale(deflection_scale: object) -> float | None:
    if deflection_scale is None:
        return None
    if not (is_real(deflection_scale) and np.isfinite(deflection_scale) and deflection_scale > 0):
        raise InputError(f"deflection_scale must be positive and finite, got {deflection_scale!r}")
    return float(deflection_scale)  # type: ignore[arg-type]


def check_url(connect: object) -> str | None:
    """A viewer's gRPC address, ``rerun+http://HOST:PORT/proxy``."""
    if connect is None:
        return None
    if not isinstance(connect, str) or not connect.startswith(_URL_SCHEMES):
        raise InputError(
            f"connect must be a Rerun viewer URL such as rerun+http://127.0.0.1:9876/proxy, "
            f"got {connect!r}"
        )
    return connect


def probe_viewer(connect: str, timeout: float = 2.0) -> str:
    """``connect`` if a server accepts TCP connections at its host and port, else InputError.

    So that streaming to a viewer that is not running fails at once, with the address,
    instead of the Rerun SDK retrying in the background and failing when the job ends.
    """
    url = check_url(connect)
    parts = urlsplit(url.replace("rerun+", "", 1).replace("rerun://", "https://", 1))
    host, port = parts.hostname or "127.0.0.1", parts.port or 9876
    try:
        with socket.create_connection((host, port), timeout=timeout):
            return url  # type: ignore[return-value]
    except OSError as exc:
        raise InputError(
            f"connect: no Rerun viewer answers at {url} ({exc.strerror or exc}); start one "
            "(`rerun`) or leave the option out"
        ) from None


def check_runs(runs: Mapping[str, Trajectory]) -> None:
    """Raise InputError for anything :func:`write_recording` cannot record faithfully."""
    if not isinstance(runs, Mapping) or len(runs) == 0:
        raise InputError("runs must be a non-empty mapping of run name -> Trajectory")
    for name, traj in runs.items():
        check_run(name, traj)


def check_run(name: object, traj: object) -> None:
    check_run_name(name)
    if not isinstance(traj, Trajectory):
        raise InputTypeError(f"run {name!r}: expected a Trajectory, got {type(traj).__name__}")
    _check_trajectory(str(name), traj)


def _check_times(name: str, label: str, t: np.ndarray) -> None:
    if t.ndim != 1:
        raise InputError(f"run {name!r}: {label} must be 1-D, got shape {t.shape}")
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) < 0):
        raise InputError(f"run {name!r}: {label} must be finite and non-decreasing (s)")


def _check_trajectory(name: str, traj: Trajectory) -> None:
    time = np.asarray(traj.time)
    _check_times(name, "time", time)
    if time.size == 0:
        raise InputError(f"run {name!r}: time is empty (nothing to record)")
    missing = [s.signal for s in SERIES if s.signal not in traj.signals]
    if missing:
        raise InputError(f"run {name!r}: signals lack {missing}")
    for signal in [s.signal for s in SERIES] + (["tip_x"] if "tip_x" in traj.signals else []):
        shape = np.shape(traj.signals[signal])
        if shape != time.shape:
            raise InputError(
                f"run {name!r}: signal {signal!r} has shape {shape}, expected "
                f"{time.shape} (one value per entry of time)"
            )
    # Sample times, the controller's record and its shapes are checked by Trajectory.
    _check_shapes(name, traj)


def _check_shapes(name: str, traj: Trajectory) -> None:
    shapes = np.asarray(traj.beam_shapes)
    shape_time = np.asarray(traj.shape_time)
    if shapes.size == 0 and shape_time.size == 0:
        return
    if shapes.ndim != 3 or shapes.shape[2] != 2 or shapes.shape[1] < 2:
        raise InputError(
            f"run {name!r}: beam_shapes has shape {shapes.shape}, expected (S, n_points >= 2, 2)"
        )
    if shape_time.shape != (shapes.shape[0],):
        raise InputError(
            f"run {name!r}: shape_time has shape {shape_time.shape}, expected "
            f"({shapes.shape[0]},) (one per beam shape)"
        )
    _check_times(name, "shape_time", shape_time)
    if not np.all(np.isfinite(shapes)):
        raise InputError(f"run {name!r}: beam_shapes holds non-finite coordinates")
