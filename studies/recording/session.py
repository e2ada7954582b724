"""A recording that is written, and optionally streamed to a viewer, while runs are computed.

:class:`RecordingSession` owns one Rerun recording stream with its sinks: an ``.rrd`` file,
a viewer it spawns (``spawn``) and/or a running viewer (``connect``). Runs are added
complete (:meth:`RecordingSession.add`) or streamed while they run
(:meth:`RecordingSession.live` gives the ``on_sample`` hook of
:func:`studies.harness.simulate`, which sends what is new every ``interval`` seconds of wall
time). :meth:`RecordingSession.close` completes the recording: the final, data-fitted
blueprint, the deflection scales, the set point; the file then holds exactly what
:func:`write_recording` writes for the same runs.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from types import TracebackType

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from fem_plant.errors import InputError
from fem_plant.rig import RigSpec
from mpc.validation import is_real
from studies.beam_drawing import hub_circle
from studies.recording._checks import (
    check_run,
    check_run_name,
    check_runs,
    check_scale,
    check_set_point,
    check_url,
    probe_viewer,
)
from studies.recording._fit import nice_scale
from studies.recording._layout import Entry, build_blueprint, fan_geometry
from studies.recording._runs import RunInfo
from studies.recording._writer import RunWriter, has_predictions, sim_time
from studies.trajectory import Trajectory

__all__ = ["RecordingSession", "recording_blueprint", "viewer_sinks", "write_recording"]

_log = logging.getLogger(__name__)

#: The spawned viewer's port (Rerun's default).
SPAWN_PORT = 9876
_HUB_COLOUR = (170, 170, 170)
_SET_POINT_COLOUR = (200, 200, 200)
#: How long closing waits for a viewer to take the data, s.
_FLUSH_TIMEOUT = 10.0


def viewer_sinks(spawn: bool = False, connect: str | None = None) -> list[rr.GrpcSink]:
    """gRPC sinks for a viewer this starts (``spawn``) and/or one already running.

    ``spawn`` starts the ``rerun`` viewer on port 9876 (or reuses one listening there);
    ``connect`` is a viewer's address, ``rerun+http://HOST:PORT/proxy``.
    """
    if connect is not None:
        connect = probe_viewer(connect)
    urls: list[str] = []
    if spawn:
        rr.spawn(port=SPAWN_PORT, connect=False)
        urls.append(f"rerun+http://127.0.0.1:{SPAWN_PORT}/proxy")
    if connect is not None and connect not in urls:
        urls.append(connect)
    return [rr.GrpcSink(url) for url in urls]


def _group_peaks(entries: Iterable[Entry]) -> dict[str, float]:
    peaks: dict[str, float] = {}
    for e in entries:
        if e.traj is None:
            continue
        w = np.asarray(e.traj.signals["tip_deflection"], dtype=float)
        peak = float(np.max(np.abs(w[np.isfinite(w)]), initial=0.0))
        peaks[e.info.group] = max(peaks.get(e.info.group, 0.0), peak)
    return peaks


def fitted_scales(entries: Iterable[Entry], rig: RigSpec) -> dict[str, float]:
    """Per group, the magnification drawing its largest tip deflection at about 0.35 L."""
    return {g: nice_scale(p, rig.beam.length) for g, p in _group_peaks(entries).items()}


class RecordingSession:
    """One Rerun recording of a set of runs: to a file, to viewers, or both, while they run.

    Parameters
    ----------
    path : str or Path or None
        The ``.rrd`` file to write (parent folders are created); None writes no file.
    rig : RigSpec
        The rig the runs are made on (beam geometry, film positions, encoder gain).
    set_point : float, optional
        The positioning set point, rad, drawn with the closed-loop runs' hub angle.
    deflection_scale : float or mapping or None
        Magnification of the beam's deflection in the beam views: one number for all, a
        mapping from group (``"manoeuvre"``, ``"open_loop_motor"``, ...) to number, or
        None to fit it when the session closes (the largest 1, 2, 5 x 10^n drawing each
        group's largest tip deflection at no more than 0.35 L; 1 until then).
    plan : iterable of str, or mapping of str to bool
        Keys of the runs to come, for the layout shown while they run, and whether each
        will have predictions (for a plain list: the runs whose last key part names a
        controller kind that records them, ``studies.registry``: the MPC).
    spawn, connect
        Also stream to a viewer started here, and/or to the viewer at ``connect``
        (``rerun+http://HOST:PORT/proxy``); see :func:`viewer_sinks`.
    application_id : str, default "flexlink-mpc"
        Rerun application id.
    recording_id : str, optional
        Rerun recording id; None draws a random one.
    name : str, optional
        The recording's name in the viewer (default: the file's stem).
    interval : float, default 0.25
        Wall time between two sends of a live run, s (four updates a second; each send
        costs a few ms of fixed Rerun overhead, so more often would cost more than 10 %
        of a FEM run).
    sinks : list, optional
        Extra Rerun sinks (e.g. ``rr.GrpcSink(url)`` for a test's own viewer).
    """

    def __init__(
        self,
        path: str | Path | None,
        rig: RigSpec,
        *,
        set_point: float | None = None,
        deflection_scale: float | Mapping[str, float] | None = None,
        plan: Iterable[str] | Mapping[str, bool] = (),
        spawn: bool = False,
        connect: str | None = None,
        application_id: str = "flexlink-mpc",
        recording_id: str | None = None,
        name: str | None = None,
        interval: float = 0.25,
        sinks: list | None = None,
    ) -> None:
        if not isinstance(rig, RigSpec):
            raise InputError(f"rig must be a RigSpec, got {type(rig).__name__}")
        self.set_point = check_set_point(set_point)
        if isinstance(deflection_scale, Mapping):
            self._fixed_scales = {str(k): check_scale(v) for k, v in deflection_scale.items()}
            self._one_scale = None
        else:
            self._fixed_scales = {}
            self._one_scale = check_scale(deflection_scale)
        if not (is_real(interval) and np.isfinite(interval) and interval >= 0):
            raise InputError(f"interval must be a non-negative time in s, got {interval!r}")
        check_url(connect)
        self.rig = rig
        self.path = Path(path) if path is not None else None
        self.interval = float(interval)
        self._entries: dict[str, Entry] = {}
        if not isinstance(plan, Mapping):
            plan = {k: RunInfo(check_run_name(k), 0).predicts for k in plan}
        expects = plan
        for key, predictions in expects.items():
            self._announce(check_run_name(key), predictions=bool(predictions))
        self._writers: dict[str, RunWriter] = {}
        self._closed = False
        self._live_failed: str | None = None
        self._set_point_end = 0.0
        self._fan = fan_geometry(max(sum(e.predictions for e in self._entries.values()), 1))

        all_sinks: list = []
        if self.path is not None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            all_sinks.append(rr.FileSink(str(self.path)))
        all_sinks += viewer_sinks(spawn, connect)
        all_sinks += list(sinks or [])
        if not all_sinks:
            raise InputError("a recording needs a path, a viewer (spawn, connect) or sinks")
        self.rec = rr.RecordingStream(application_id, recording_id=recording_id)
        self.rec.set_sinks(*all_sinks, default_blueprint=self._blueprint(fitted=False))
        self.rec.send_recording_name(name or (self.path.stem if self.path else "flexlink-mpc"))
        self._log_static()

    # ------------------------------------------------------------------ runs
    def live(self, name: str) -> Callable[[int, Callable[[], Trajectory]], None]:
        """The ``on_sample`` hook that streams run ``name`` while ``simulate`` computes it.

        It sends what is new at most every ``interval`` seconds of wall time; it never
        raises (a logging failure is reported once and the rest of the run is sent by
        :meth:`add`). Pass the finished trajectory to :meth:`add`.
        """
        check_run_name(name)
        self._announce(name, predictions=RunInfo(name, 0).predicts)
        last = [time.perf_counter()]

        def on_sample(k: int, partial: Callable[[], Trajectory]) -> None:
            if self._live_failed is not None or self._closed:
                return
            now = time.perf_counter()
            if now - last[0] < self.interval:
                return
            last[0] = now
            try:
                traj = partial()
                self._writer(name, traj).send(traj)
            except Exception as exc:  # streaming must never stop a run
                self._live_failed = f"{type(exc).__name__}: {exc}"
                _log.warning("live recording of %s stopped: %s", name, self._live_failed)

        return on_sample

    def add(self, name: str, traj: Trajectory) -> None:
        """Record the finished run ``name`` (what a live stream has not sent yet)."""
        if self._closed:
            raise InputError("the recording session is closed")
        check_run(name, traj)
        entry = self._announce(name, predictions=has_predictions(traj))
        entry.traj, entry.predictions = traj, has_predictions(traj)
        self._writer(name, traj).send(traj, final=True)

    def _refit(self) -> None:
        """Fit the deflection scales to the finished runs, re-log the ones that changed, and
        send the blueprint fitted to them (made active).

        Done once, on closing: a refit costs about 0.1 s (the fitting and Rerun's
        blueprint encoding), too much to repeat after every run while streaming, so a live
        viewer shows the viewer's automatic ranges and the true deflection until the end.
        """
        finished = [e for e in self._entries.values() if e.traj is not None]
        fitted = self._scales(finished)
        for name, writer in self._writers.items():
            scale = fitted.get(self._entries[name].info.group, writer.scale)
            if scale != writer.scale:
                writer.set_deflection_scale(scale)
        blueprint = build_blueprint(
            finished, self.rig, set_point=self.set_point, scales=fitted, fitted=True
        )
        self.rec.send_blueprint(blueprint, make_active=True, make_default=True)

    @property
    def runs(self) -> dict[str, Trajectory]:
        """The finished runs, in order."""
        return {k: e.traj for k, e in self._entries.items() if e.traj is not None}

    def close(self) -> Path | None:
        """Complete the recording (fitted blueprint and scales) and close its sinks."""
        if self._closed:
            return self.path
        self._closed = True
        try:
            entries = [e for e in self._entries.values() if e.traj is not None]
            self._refit()
            t_end = max((float(e.traj.time[-1]) for e in entries), default=0.0)
            for name, writer in self._writers.items():
                if writer.end_time < t_end - 1e-12:
                    traj = self._entries[name].traj
                    step = traj.Ts if traj is not None else 0.0
                    writer.clear_beam(writer.end_time + step)
            self._log_set_point(entries)
            try:
                self.rec.flush(timeout_sec=_FLUSH_TIMEOUT)
            except RuntimeError as exc:  # a viewer went away: the file is still complete
                _log.warning("recording: a viewer did not take the data: %s", exc)
        finally:
            self.rec.disconnect()
        return self.path

    def __enter__(self) -> RecordingSession:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    # ------------------------------------------------------------------ internals
    def _announce(self, name: str, predictions: bool) -> Entry:
        entry = self._entries.get(name)
        if entry is None:
            entry = Entry(RunInfo(name, len(self._entries)), None, predictions)
            self._entries[name] = entry
        return entry

    def _scale(self, group: str) -> float:
        if self._one_scale is not None:
            return self._one_scale
        return self._fixed_scales.get(group) or 1.0

    def _scales(self, entries: list[Entry]) -> dict[str, float]:
        groups = {e.info.group for e in self._entries.values()}
        if self._one_scale is not None:
            return dict.fromkeys(groups, self._one_scale)
        fitted = fitted_scales(entries, self.rig)
        return {g: self._fixed_scales.get(g) or fitted.get(g, 1.0) for g in groups}

    def _writer(self, name: str, traj: Trajectory) -> RunWriter:
        writer = self._writers.get(name)
        if writer is None:
            info = self._entries[name].info
            writer = RunWriter(self.rec, info, self.rig, self._scale(info.group), *self._fan)
            self._writers[name] = writer
            if not info.open_loop:
                self._log_set_point_until(float(traj.meta.get("duration", traj.time[-1])))
        return writer

    def _blueprint(self, fitted: bool) -> rrb.Blueprint:
        entries = list(self._entries.values())
        scales = {e.info.group: self._scale(e.info.group) for e in entries}
        return build_blueprint(
            entries, self.rig, set_point=self.set_point, scales=scales, fitted=fitted
        )

    def _log_static(self) -> None:
        rec = self.rec
        rec.log("/beam", rr.Transform3D(scale=[1.0, -1.0, 1.0]), static=True)
        rec.log(
            "/beam/hub",
            rr.LineStrips2D(
                [hub_circle(self.rig)], colors=[_HUB_COLOUR], labels=["hub"], show_labels=False
            ),
            static=True,
        )
        if self.set_point is not None:
            reach = 1.08 * (self.rig.hub.radius + self.rig.beam.length)
            sp = self.set_point
            rec.log(
                "/beam/set_point",
                rr.LineStrips2D(
                    [[[0.0, 0.0], [reach * np.cos(sp), reach * np.sin(sp)]]],
                    colors=[(90, 90, 90)],
                    radii=rr.Radius.ui_points(0.5),
                    labels=[f"set point {np.degrees(sp):g}°"],
                    show_labels=True,
                    draw_order=-1.0,
                ),
                static=True,
            )
            rec.log(
                "/theta/set_point",
                rr.SeriesLines(colors=[_SET_POINT_COLOUR], widths=[1.0], names=["set point"]),
                static=True,
            )

    def _log_set_point_until(self, t_end: float) -> None:
        if self.set_point is None or t_end <= self._set_point_end:
            return
        self._set_point_end = t_end
        value = float(np.degrees(self.set_point))
        self.rec.send_columns(
            "/theta/set_point",
            indexes=[sim_time(np.array([0.0, t_end]))],
            columns=rr.Scalars.columns(scalars=np.array([value, value])),
        )

    def _log_set_point(self, entries: list[Entry]) -> None:
        ends = [float(e.traj.time[-1]) for e in entries if not e.info.open_loop]
        if ends:
            self._log_set_point_until(max(ends))


def _auto_scales(runs: Mapping[str, Trajectory], rig: RigSpec) -> dict[str, float]:
    entries = [Entry(RunInfo(k, i), t, has_predictions(t)) for i, (k, t) in enumerate(runs.items())]
    return fitted_scales(entries, rig)


def write_recording(
    path: str | Path,
    runs: Mapping[str, Trajectory],
    rig: RigSpec,
    *,
    set_point: float | None = None,
    deflection_scale: float | None = None,
    application_id: str = "flexlink-mpc",
    recording_id: str | None = None,
    spawn: bool = False,
    connect: str | None = None,
) -> Path:
    """Write finished runs to one Rerun recording (``.rrd``) with its blueprint.

    The entry point for recordings of saved trajectories (the mismatch report's
    ``summary.rrd``, any set of ``Trajectory.load``-ed runs).

    Parameters
    ----------
    path : str or Path
        Output file; its parent folders are created. Conventionally ends in ``.rrd``.
    runs : Mapping[str, Trajectory]
        Named runs, e.g. ``{"fem/mpc": ..., "reduced/pi": ...}``: keys of ``/``-separated
        parts of letters, digits, ``_`` and ``-``, ``[<plant>/]<controller>``. The first
        part names the plant (columns of the layout; ``fem`` and ``reduced`` are known),
        the last the controller (``mpc`` blue, ``pi`` orange; ``best``, ``nominal``,
        ``worst`` green, blue, red); runs whose last part starts with ``open_loop`` are
        open-loop tests, shown apart. Insertion order is the legend order.
    rig : RigSpec
        The rig the runs were made on: beam length, hub radius and film positions (m),
        the encoder gain ``hub.encoder_gain`` (V/rad) that turns the MPC's predicted
        ``v_theta`` into a predicted angle.
    set_point : float, optional
        The positioning set point, rad; drawn with the closed-loop runs' hub angle and as
        a ray in their beam view.
    deflection_scale : float, optional
        Magnification of the deflection in the beam views only (the time series hold the
        true values). None fits one per group (closed loop, each open-loop test): the
        largest 1, 2, 5 x 10^n drawing its largest tip deflection at no more than 0.35 L.
    application_id : str, default "flexlink-mpc"
        Rerun application id (the viewer groups recordings and blueprints by it).
    recording_id : str, optional
        Rerun recording id; None lets Rerun draw a random one.
    spawn : bool, default False
        Also start a Rerun viewer and send it the same data.
    connect : str, optional
        Also send the data to the viewer at this address (``rerun+http://HOST:PORT/proxy``).

    Returns
    -------
    Path
        ``path``, complete and closed (``rerun rrd verify`` passes on it).

    Raises
    ------
    InputError
        No runs; a bad run name; a trajectory whose arrays disagree in shape, lack
        signals, or hold times that are not finite and non-decreasing; a non-finite set
        point; a deflection scale that is not positive and finite; a bad viewer URL.
        Nothing is written then.

    Notes
    -----
    A run that stopped early (``Trajectory.error``) is recorded up to where it stopped,
    its error is logged to ``/events/<run>`` at its last record time, and its beam is
    removed from the beam view one sample later (as every run that ends before the
    recording's longest run).
    """
    check_runs(runs)
    check_set_point(set_point)
    scale = check_scale(deflection_scale)
    check_url(connect)
    scales: float | dict[str, float] = scale if scale is not None else _auto_scales(runs, rig)
    session = RecordingSession(
        path,
        rig,
        set_point=set_point,
        deflection_scale=scales,
        plan={name: has_predictions(traj) for name, traj in runs.items()},
        spawn=spawn,
        connect=connect,
        application_id=application_id,
        recording_id=recording_id,
    )
    with session:
        for name, traj in runs.items():
            session.add(name, traj)
    return Path(path)


def recording_blueprint(
    runs: Mapping[str, Trajectory],
    rig: RigSpec,
    *,
    set_point: float | None = None,
    deflection_scale: float | None = None,
) -> rrb.Blueprint:
    """The blueprint :func:`write_recording` stores for these runs (see ``_layout``)."""
    check_runs(runs)
    entries = [Entry(RunInfo(k, i), t, has_predictions(t)) for i, (k, t) in enumerate(runs.items())]
    scale = check_scale(deflection_scale)
    scales = fitted_scales(entries, rig)
    groups = {e.info.group for e in entries}
    scales = {g: scale if scale is not None else scales.get(g, 1.0) for g in groups}
    return build_blueprint(
        entries, rig, set_point=check_set_point(set_point), scales=scales, fitted=True
    )
