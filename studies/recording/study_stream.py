"""Live view of a mismatch study: every finished case, its metrics, the study's progress.

A :class:`StudyStream` is opened with the same sinks as the paper job's recording (a file,
a spawned viewer, a running viewer) and is fed by the study runner, in the process that
collects the results:

- :meth:`StudyStream.case_finished` for each finished case: its time histories (hub angle,
  tip deflection, actuator voltage, on ``sim_time``, coloured by status) and its metrics,
  appended to one bar chart per metric (cases in the order they finished);
- :meth:`StudyStream.progress` after each case: done, failed, unstable out of the total, as
  a text panel.

Entities: ``/cases/<quantity>/<case_id>`` (deg, mm, V at ``sim_time``),
``/metrics/<metric>`` (static bar charts), ``/progress/summary`` (static markdown), ``/log``
(one line per case, on the ``case`` sequence timeline, its finish order, and at
``sim_time`` 0).
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Mapping
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from fem_plant.errors import InputError
from mpc.validation import check_integer
from studies.metrics import METRICS
from studies.recording._checks import check_url
from studies.recording._writer import SERIES_BY_ENTITY, sim_time
from studies.recording.session import viewer_sinks
from studies.trajectory import Trajectory

__all__ = ["StudyStream"]

_log = logging.getLogger(__name__)

def _streamed() -> dict[str, tuple[float, str, str]]:
    """The metrics drawn per case (``Metric.streamed``): name -> (display scale, unit,
    title)."""
    out = {}
    for name in METRICS.where("streamed"):
        m = METRICS[name]
        title = f"{m.label} ({m.note})" if m.note else m.label
        out[name] = (m.display_scale, m.display_unit, title)
    return out


_CASE_SERIES = ("theta", "tip_deflection", "v_p")
_STATUS_COLOURS = {
    "ok": (31, 119, 180, 150),
    "unstable": (214, 39, 40, 230),
    "failed": (127, 127, 127, 230),
}
_CASE = "case"


class StudyStream:
    """Streams a study's cases to Rerun as they finish.

    Parameters
    ----------
    study : str
        The study's name (the recording's name in the viewer).
    path : str or Path, optional
        Also write the stream to this ``.rrd`` file.
    spawn, connect
        Stream to a viewer started here and/or to the viewer at ``connect``
        (``rerun+http://HOST:PORT/proxy``); see :func:`studies.recording.viewer_sinks`.
    total : int, optional
        The number of cases, if known before the first one finishes.
    application_id : str, default "flexlink-mpc"
    recording_id : str, optional
    sinks : list, optional
        Extra Rerun sinks.
    """

    def __init__(
        self,
        study: str,
        *,
        path: str | Path | None = None,
        spawn: bool = False,
        connect: str | None = None,
        total: int | None = None,
        application_id: str = "flexlink-mpc",
        recording_id: str | None = None,
        sinks: list | None = None,
    ) -> None:
        if not isinstance(study, str) or not study:
            raise InputError(f"study must be a non-empty name, got {study!r}")
        check_url(connect)
        all_sinks: list = []
        if path is not None:
            Path(path).parent.mkdir(parents=True, exist_ok=True)
            all_sinks.append(rr.FileSink(str(path)))
        all_sinks += viewer_sinks(spawn, connect)
        all_sinks += list(sinks or [])
        if not all_sinks:
            raise InputError("a study stream needs a path, a viewer (spawn, connect) or sinks")
        self.study = study
        self.path = Path(path) if path is not None else None
        self.total = total
        self._metrics = _streamed()
        self._values: dict[str, list[float]] = {k: [] for k in self._metrics}
        self._n = 0
        self._t0 = time.perf_counter()
        self._closed = False
        self.rec = rr.RecordingStream(application_id, recording_id=recording_id)
        self.rec.set_sinks(*all_sinks, default_blueprint=_blueprint())
        self.rec.send_recording_name(f"study {study}")
        self._summary(0, 0, 0, total)

    def case_finished(
        self, result: Mapping[str, Any], trajectory: Trajectory | None = None
    ) -> None:
        """Log one finished case: its metrics and, when given, its time histories.

        Parameters
        ----------
        result : mapping
            The case's result as :func:`studies.mismatch.case.run_case` returns it
            (``case_id``, ``status``, ``reason``, ``metrics``, ...).
        trajectory : Trajectory, optional
            The case's run (``run_case(config, return_trajectory=True)``).
        """
        if self._closed:
            raise InputError("the study stream is closed")
        case_id = str(result.get("case_id", f"case{self._n}"))
        status = str(result.get("status", "ok"))
        metrics = result.get("metrics") or {}
        self._n += 1
        index = self._n
        for key, (scale, _, _) in self._metrics.items():
            value = metrics.get(key)
            number = float(value) * scale if isinstance(value, int | float) else math.nan
            self._values[key].append(number if math.isfinite(number) else 0.0)
            self.rec.log(
                f"/metrics/{key}",
                rr.BarChart(np.array(self._values[key]), abscissa=np.arange(1, index + 1)),
                static=True,
            )
        parts = [f"{status}"]
        for key, (scale, unit, title) in self._metrics.items():
            value = metrics.get(key)
            if isinstance(value, int | float) and math.isfinite(value):
                parts.append(f"{title} {value * scale:.3g} {unit}")
        if result.get("reason"):
            parts.append(str(result["reason"]))
        level = {"ok": "INFO", "unstable": "WARN"}.get(status, "ERROR")
        self.rec.send_columns(
            "/log",
            # At sim_time 0 as well, so the log shows on the timeline the views use.
            indexes=[rr.TimeColumn(_CASE, sequence=[index]), sim_time(np.zeros(1))],
            columns=rr.TextLog.columns(
                text=[f"#{index} {case_id}: " + "; ".join(parts)], level=[level]
            ),
        )
        if trajectory is not None and len(trajectory.time):
            colour = _STATUS_COLOURS.get(status, _STATUS_COLOURS["failed"])
            time_col = sim_time(trajectory.time)
            for entity in _CASE_SERIES:
                spec = SERIES_BY_ENTITY[entity]
                path = f"/cases/{entity}/{case_id}"
                values = np.asarray(trajectory.signals[spec.signal], dtype=float) * spec.scale
                self.rec.log(
                    path,
                    rr.SeriesLines(colors=[colour], widths=[1.0], names=[f"#{index} {status}"]),
                    static=True,
                )
                self.rec.send_columns(
                    path, indexes=[time_col], columns=rr.Scalars.columns(scalars=values)
                )

    def progress(self, done: int, failed: int, unstable: int, total: int) -> None:
        """Log the study's progress: cases done (of which failed, unstable) out of total."""
        for name, value in (
            ("done", done),
            ("failed", failed),
            ("unstable", unstable),
            ("total", total),
        ):
            check_integer(name, value, minimum=0)
        self.total = total
        self._summary(done, failed, unstable, total)

    def _summary(self, done: int, failed: int, unstable: int, total: int | None) -> None:
        of = f" of {total}" if total is not None else ""
        ok = done - failed - unstable
        elapsed = time.perf_counter() - self._t0
        text = (
            f"# Study {self.study}\n\n**{done}{of}** cases done: {ok} ok, {unstable} unstable, "
            f"{failed} failed ({elapsed:.1f} s).\n\nTime histories: blue ok, red unstable, "
            "grey failed. Metrics: one bar per case, in the order they finished."
        )
        self.rec.log(
            "/progress/summary",
            rr.TextDocument(text, media_type=rr.MediaType.MARKDOWN),
            static=True,
        )

    def close(self) -> None:
        """Flush and close the stream's sinks."""
        if self._closed:
            return
        self._closed = True
        try:
            self.rec.flush(timeout_sec=10.0)
        except RuntimeError as exc:  # a viewer went away: the file is still complete
            _log.warning("study stream: a viewer did not take the data: %s", exc)
        finally:
            self.rec.disconnect()

    def __enter__(self) -> StudyStream:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


def _blueprint() -> rrb.Blueprint:
    series = [
        rrb.TimeSeriesView(
            origin=f"/cases/{entity}",
            name=f"every case: {SERIES_BY_ENTITY[entity].title} ({SERIES_BY_ENTITY[entity].unit})",
            plot_legend=rrb.PlotLegend(visible=False),
        )
        for entity in _CASE_SERIES
    ]
    metrics = [
        rrb.BarChartView(
            origin=f"/metrics/{key}",
            name=f"{title} ({unit}) per case",
            plot_legend=rrb.PlotLegend(visible=False),
        )
        for key, (_, unit, title) in _streamed().items()
    ]
    progress = rrb.Vertical(
        rrb.TextDocumentView(origin="/progress/summary", name="Progress"),
        rrb.TextLogView(origin="/log", name="Cases as they finish"),
        row_shares=[1, 3],
    )
    return rrb.Blueprint(
        rrb.Tabs(
            rrb.Horizontal(rrb.Vertical(*series), progress, column_shares=[3, 2], name="Cases"),
            rrb.Grid(*metrics, grid_columns=2, name="Metrics"),
            active_tab=0,
        ),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(state="collapsed", timeline="sim_time"),
        collapse_panels=False,
    )
