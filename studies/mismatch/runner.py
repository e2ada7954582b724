"""Run a study's cases (in this process, local worker processes, or a Dask cluster), resumably.

The results folder (the layout the dataset and the report read)::

    <out>/study.json             the study: format, base, grid, monte_carlo, varied keys, count
    <out>/cases/<case_id>.npz    a finished case's Trajectory (written first)
    <out>/cases/<case_id>.json   a finished case: config, status, reason, metrics, code, ...
    <out>/log.jsonl              one line per case computed: where, when, wall time, traceback
    <out>/.lock                  who is running on this folder (see studies.mismatch.lock)

Faults, and what happens (also in docs/studies.md):

* **Finished cases are never lost.** Each is written as soon as it arrives, trajectory then
  result, each through a temporary file renamed into place, so a ``.json`` exists only with
  its complete trajectory. A re-run skips every case whose file is complete and was
  computed by the same code (:func:`code_fingerprint` of the modules a case runs).
* **Ctrl-C (SIGINT) or SIGTERM**: no new case starts, finished ones still in the pipe are
  saved, running ones are abandoned (their workers ended at once), the run prints how many
  cases are saved and raises :class:`Interrupted` (the CLI exits 130, or 143 for SIGTERM).
  A second Ctrl-C stops at once.
* **SIGKILL of the runner**: local workers notice at once (Linux) or within 0.5 s and exit.
* **A second run on the same folder** refuses (:class:`~studies.mismatch.lock.FolderLock`);
  a killed run's lock does not block the next.
* **A bad case file** (not UTF-8, not JSON, not an object, fields missing, a missing
  trajectory) is named in a warning, renamed ``<case_id>.json.bad`` and recomputed.
* **A worker that dies** while running a case records that case ``failed`` with how the
  worker ended; the study goes on (``retry_failed`` recomputes failed cases).
* **Dask**: an unreachable scheduler fails after ``connect_timeout`` s; no live worker for
  ``worker_timeout`` s, or a lost scheduler, stops the study with a :class:`RunError` that
  says how many cases are saved and to re-run to resume.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import shutil
import signal
import threading
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO, overload

from fem_plant.errors import InputError, RunError
from studies.mismatch.case import execute_case, run_case  # noqa: F401 - run_case: the one a case runs
from studies.mismatch.lock import FolderLock
from studies.mismatch.pool import DaskExecutor, InProcess, Lost, ProcessPool
from studies.mismatch.spec import STUDY_FORMAT, Case, StudySpec
from studies.outdir import prepare_folder, write_atomic
from studies.progress import Progress

__all__ = [
    "CASE_CODE",
    "Interrupted",
    "StudyResults",
    "code_fingerprint",
    "read_case_file",
    "run_case_safely",
    "run_study",
    "stored_results",
]

STATUSES = ("ok", "unstable", "failed")

#: The code a case's result depends on (paths from the repository root): a change here
#: recomputes the cases; a change anywhere else (runner, report, CLI) does not.
CASE_CODE = (
    "fem_plant",
    "reduced_model",
    "mpc",
    "studies/build.py",
    "studies/config.py",
    "studies/controllers.py",
    "studies/harness.py",
    "studies/loop.py",
    "studies/metrics.py",
    "studies/plant.py",
    "studies/trajectory.py",
    "studies/mismatch/case.py",
)


def code_fingerprint() -> str:
    """12 hex digits of the SHA-1 of every source file in :data:`CASE_CODE`.

    Stored with each result: a case computed by other code is computed again on resume,
    so a study never mixes results of two versions of the models or the controller.
    """
    root = Path(__file__).resolve().parents[2]
    digest = hashlib.sha1()
    for entry in CASE_CODE:
        target = root / entry
        paths = sorted(target.rglob("*.py")) if target.is_dir() else [target]
        for path in paths:
            digest.update(path.relative_to(root).as_posix().encode())
            digest.update(path.read_bytes())
    return digest.hexdigest()[:12]


def run_case_safely(config: dict[str, Any]) -> dict[str, Any]:
    """:func:`run_case`, but an exception becomes a ``failed`` result naming it (the result
    dict of :func:`studies.mismatch.case.execute_case`, without the trajectory)."""
    return execute_case(config, save_trajectory=False)[0]


class Interrupted(KeyboardInterrupt):
    """The study was stopped by a signal; every finished case is saved.

    Attributes
    ----------
    signum : int
        The signal (SIGINT for Ctrl-C, SIGTERM).
    saved, total : int
        Cases saved in the folder, cases in the study.
    """

    def __init__(self, signum: int, saved: int, total: int) -> None:
        super().__init__(f"interrupted by {signal.Signals(signum).name}: {saved} of {total} saved")
        self.signum, self.saved, self.total = signum, saved, total


# ----------------------------------------------------------------------------- case files
def read_case_file(
    path: str | Path, case_id: str | None = None
) -> tuple[dict[str, Any] | None, str | None]:
    """Read and check one ``cases/<case_id>.json``: ``(record, None)`` or ``(None, problem)``.

    A record is complete when it is a UTF-8 JSON object of this case with a known
    ``status``, ``metrics`` (an object; null only for a case that is not ok), ``config``,
    ``code`` and, when it names one, an existing non-empty trajectory file.
    """
    path = Path(path)
    case_id = case_id or path.stem
    try:
        text = path.read_bytes().decode("utf-8")
    except OSError as err:
        return None, f"cannot be read ({err.strerror or err})"
    except UnicodeDecodeError as err:
        return None, f"is not UTF-8 text ({err.reason} at byte {err.start})"
    try:
        record = json.loads(text)
    except json.JSONDecodeError as err:
        return None, f"is not valid JSON ({err.msg}, line {err.lineno})"
    if not isinstance(record, dict):
        return None, f"is not a JSON object (a {type(record).__name__})"
    missing = [k for k in ("case_id", "status", "metrics", "config", "code") if k not in record]
    if missing:
        return None, f"has no {', '.join(repr(k) for k in missing)}"
    if record["case_id"] != case_id:
        return None, f"holds case {record['case_id']!r}, not {case_id!r}"
    if record["status"] not in STATUSES:
        return None, f"has an unknown status {record['status']!r}"
    metrics = record["metrics"]
    if not isinstance(metrics, dict) and not (metrics is None and record["status"] != "ok"):
        return None, f"has status {record['status']!r} but metrics {metrics!r}"
    traj = record.get("trajectory")
    if traj is not None:
        npz = path.with_name(str(traj))
        if not isinstance(traj, str) or not npz.is_file() or npz.stat().st_size == 0:
            return None, f"names a trajectory {traj!r} that is missing"
    return record, None


@dataclass
class _Scan:
    todo: set[int]
    counts: dict[str, int]
    done: int
    stale: int
    bad: list[tuple[str, str]]
    foreign: int


def _scan(spec: StudySpec, cases_dir: Path, code: str, retry_failed: bool) -> _Scan:
    """Which cases still need computing (one pass over the study, one read per file)."""
    existing = {e.name for e in os.scandir(cases_dir) if e.name.endswith(".json")}
    scan = _Scan(set(), {s: 0 for s in STATUSES}, 0, 0, [], 0)
    ids: set[str] = set()
    for index, case in enumerate(spec.iter_cases()):
        ids.add(case.case_id)
        name = f"{case.case_id}.json"
        if name in existing:
            record, problem = read_case_file(cases_dir / name, case.case_id)
            if record is not None:
                current = record["code"] == code
                if current and not (retry_failed and record["status"] == "failed"):
                    scan.counts[record["status"]] += 1
                    scan.done += 1
                    continue
                scan.stale += 1
            else:
                scan.bad.append((name, str(problem)))
                with contextlib.suppress(OSError):
                    os.replace(cases_dir / name, cases_dir / f"{name}.bad")
        scan.todo.add(index)
    scan.foreign = sum(1 for name in existing if name[: -len(".json")] not in ids)
    return scan


def _record(case: Case, result: dict[str, Any], code: str, trajectory: str | None) -> dict:
    return {
        "case_id": case.case_id,
        "label": case.label,
        "variation": case.variation,
        "config": result.get("config", case.config),
        "status": result["status"],
        "reason": result["reason"],
        "metrics": result["metrics"],
        "wall_time_s": result["wall_time_s"],
        "code": code,
        "trajectory": trajectory,
    }


def _save(
    cases_dir: Path, log: Path, case: Case, payload: Any, code: str, where: str
) -> dict[str, Any]:
    """Write one finished case: trajectory, then result (each atomically), then the log."""
    tb = None
    if isinstance(payload, Lost):
        result = {
            "config": case.config,
            "status": "failed",
            "reason": payload.reason,
            "metrics": None,
            "wall_time_s": float("nan"),
        }
        blob = None
    else:
        result, blob, tb = payload
    npz = cases_dir / f"{case.case_id}.npz"
    if blob is not None:
        write_atomic(npz, blob)
    else:
        npz.unlink(missing_ok=True)  # a trajectory of an earlier computation of this case
    record = _record(case, result, code, npz.name if blob is not None else None)
    write_atomic(cases_dir / f"{case.case_id}.json", json.dumps(record, indent=1, default=float))
    entry = {
        "case_id": case.case_id,
        "status": record["status"],
        "where": where,
        "wall_time_s": record["wall_time_s"],
        "finished": time.time(),
    }
    if tb:
        entry["traceback"] = tb
    fd = os.open(log, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    try:
        os.write(fd, (json.dumps(entry) + "\n").encode())  # one write: lines never interleave
    finally:
        os.close(fd)
    return record


def _move_old_format(out: Path, stream: Progress) -> None:
    """Results of the format before v2 go to ``<out>/previous/`` (they are recomputed)."""
    study = out / "study.json"
    try:
        fmt = json.loads(study.read_text(encoding="utf-8")).get("format")
    except (OSError, ValueError, AttributeError):
        fmt = None if study.exists() else STUDY_FORMAT
    if fmt == STUDY_FORMAT:
        return
    old = out / "previous"
    old.mkdir(exist_ok=True)
    for name in ("cases", "log.jsonl", "study.json"):
        if (out / name).exists():
            target = old / name
            if target.exists():
                shutil.rmtree(target) if target.is_dir() else target.unlink()
            os.replace(out / name, target)
    stream.write(
        f"note: {out} held results of an earlier format; moved to {old}, every case is computed"
    )


# ----------------------------------------------------------------------------- results
class StudyResults(Sequence[dict[str, Any]]):
    """What :func:`run_study` returns: counts at once, the stored results on demand.

    Attributes
    ----------
    out : Path
        The results folder.
    n_cases : int
        Cases in the study.
    counts : dict[str, int]
        Stored cases by status (``ok``, ``unstable``, ``failed``).
    computed : int
        Cases computed by this run (the others were already stored).

    As a sequence: the stored case records (``cases/<case_id>.json``, with ``label`` and
    ``variation``) in the study's case order, read when first used.
    """

    def __init__(self, spec: StudySpec, out: Path, counts: dict[str, int], computed: int) -> None:
        self.spec, self.out = spec, out
        self.n_cases = spec.n_cases
        self.counts = counts
        self.computed = computed
        self._records: list[dict[str, Any]] | None = None

    @property
    def saved(self) -> int:
        """Cases stored in the folder."""
        return sum(self.counts.values())

    def _load(self) -> list[dict[str, Any]]:
        if self._records is None:
            self._records = stored_results(self.out, self.spec)
        return self._records

    def __len__(self) -> int:
        return len(self._load())

    @overload
    def __getitem__(self, index: int) -> dict[str, Any]: ...
    @overload
    def __getitem__(self, index: slice) -> list[dict[str, Any]]: ...
    def __getitem__(self, index: Any) -> Any:
        return self._load()[index]

    def __iter__(self) -> Iterator[dict[str, Any]]:
        return iter(self._load())


def stored_results(out_dir: str | Path, spec: StudySpec) -> list[dict[str, Any]]:
    """The stored, complete case records of ``spec`` in its case order (missing or bad
    files are left out), each with the case's ``label`` and ``variation``."""
    cases_dir = Path(out_dir) / "cases"
    records = []
    for case in spec.iter_cases():
        path = cases_dir / f"{case.case_id}.json"
        if path.exists():
            record, _ = read_case_file(path, case.case_id)
            if record is not None:
                records.append(record | {"label": case.label, "variation": case.variation})
    return records


# ----------------------------------------------------------------------------- the run
class _Stop:
    """Signal handling of a run: the first SIGINT/SIGTERM asks to stop, a second forces it."""

    def __init__(self, executor: Any) -> None:
        self.signum: int | None = None
        self._executor = executor
        self._saved: dict[int, Any] = {}

    def _handle(self, signum: int, frame: Any) -> None:
        first = self.signum is None
        self.signum = self.signum or signum
        if not first or getattr(self._executor, "running", False):
            raise KeyboardInterrupt  # a second signal, or a case running in this process

    def __enter__(self) -> _Stop:
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self._saved[sig] = signal.signal(sig, self._handle)
        return self

    def __exit__(self, *exc: Any) -> None:
        for sig, handler in self._saved.items():
            signal.signal(sig, handler)


def _check_options(workers: Any, connect_timeout: Any, worker_timeout: Any) -> None:
    if workers is not None and (
        isinstance(workers, bool) or not isinstance(workers, int) or workers < 1
    ):
        raise InputError(f"workers: must be an integer >= 1, got {workers!r}")
    for name, value in (("connect_timeout", connect_timeout), ("worker_timeout", worker_timeout)):
        if isinstance(value, bool) or not isinstance(value, int | float) or not value > 0:
            raise InputError(f"{name}: must be a positive time in s, got {value!r}")


def run_study(
    spec: StudySpec,
    out_dir: str | Path,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: bool = True,
    stream: TextIO | None = None,
    save_trajectories: bool = True,
    retry_failed: bool = False,
    connect_timeout: float = 5.0,
    worker_timeout: float = 60.0,
    on_case: CaseListener | None = None,
) -> StudyResults:
    """Run every case of ``spec`` that has no complete result yet.

    Parameters
    ----------
    spec : StudySpec
        The validated study (:func:`load_study`: every key checked, the count bounded).
    out_dir : path
        The study's results folder (layout in the module docstring).
    workers : int, optional
        Local worker processes (default: every core; 1 runs the cases in this process).
    scheduler : str, optional
        Dask scheduler address; overrides ``spec.scheduler``. Results are the same as the
        local run's, case for case.
    progress : bool
        Progress bar (cases done, ok, unstable, failed, ETA) on ``stream`` (stderr).
    save_trajectories : bool
        Save each case's Trajectory as ``cases/<case_id>.npz`` (FEM cases with beam shapes
        every 0.02 s); False for very large studies.
    retry_failed : bool
        Recompute stored cases whose status is ``failed``.
    connect_timeout : float
        Seconds to wait for the Dask scheduler.
    worker_timeout : float
        Seconds without a live Dask worker before the study stops.
    on_case : callable, optional
        ``on_case(record, trajectory_path, counts, total)`` after each case computed now is
        saved (``record``: the stored result; ``trajectory_path``: its ``.npz`` or None;
        ``counts``: statuses of every saved case so far; ``total``: the study's cases), e.g.
        to stream it to a Rerun viewer (:class:`studies.recording.StudyStream`). An
        exception in it is reported once and the study goes on without it.

    Returns
    -------
    StudyResults
        Counts, and the stored records as a sequence.

    Raises
    ------
    InputError
        ``out_dir`` (or its ``cases`` folder) is a file or cannot be written.
    RunError
        Another run holds the folder; the Dask scheduler is unreachable or lost, or no
        worker is left; a result cannot be written. Finished cases are kept.
    Interrupted
        SIGINT or SIGTERM; finished cases are kept.
    """
    _check_options(workers, connect_timeout, worker_timeout)
    out = prepare_folder(out_dir, "out_dir")
    notes = Progress(0, enabled=False, stream=stream)  # messages before the bar exists
    with FolderLock(out):
        _move_old_format(out, notes)
        cases_dir = prepare_folder(out / "cases", "out_dir")
        for stale in cases_dir.glob(".*.tmp"):  # partial writes of a killed run
            stale.unlink(missing_ok=True)
        write_atomic(out / "study.json", json.dumps(spec.study_json(), indent=1))
        code = code_fingerprint()
        scan = _scan(spec, cases_dir, code, retry_failed)
        for name, problem in scan.bad:
            notes.write(f"warning: {cases_dir / name} {problem}; recomputing the case")
        if scan.foreign:
            notes.write(
                f"note: {scan.foreign} case file(s) in {cases_dir} are not cases of this study "
                "(an earlier version of it?); left as they are"
            )
        counts = dict(scan.counts)
        if not scan.todo:
            _write_tables(out, notes)
            return StudyResults(spec, out, counts, 0)
        total = scan.done + len(scan.todo)
        if scan.done:
            notes.write(f"{scan.done} of {total} cases already done, skipped")
        computed = _compute(
            spec, out, scan, code, counts, total, workers, scheduler or spec.scheduler,
            progress, stream, save_trajectories, connect_timeout, worker_timeout, on_case,
        )  # fmt: skip
        _write_tables(out, notes)
    return StudyResults(spec, out, counts, computed)


#: ``on_case(record, trajectory_path, counts, total)``: see :func:`run_study`.
CaseListener = Callable[[dict[str, Any], Path | None, Mapping[str, int], int], None]


def _notify(
    listener: CaseListener | None,
    record: dict[str, Any],
    cases_dir: Path,
    counts: Mapping[str, int],
    total: int,
    bar: Progress,
) -> CaseListener | None:
    """Tell ``listener`` of a saved case; a listener that fails is dropped (returns None)."""
    if listener is None:
        return None
    path = cases_dir / record["trajectory"] if record["trajectory"] else None
    try:
        listener(record, path, dict(counts), total)
    except Exception as exc:  # a viewer gone, a bad listener: never the study's problem
        bar.write(f"warning: on_case listener failed ({type(exc).__name__}: {exc}); ignored")
        return None
    return listener


def _write_tables(out: Path, notes: Progress) -> None:
    """The results table (``results.parquet``, ``cases.csv``) of a finished run."""
    import warnings

    from studies.mismatch.dataset import SkippedCaseWarning, write_tables

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", SkippedCaseWarning)
        write_tables(out)
    for warning in caught:
        notes.write(f"note: {warning.message}")


def _compute(
    spec: StudySpec,
    out: Path,
    scan: _Scan,
    code: str,
    counts: dict[str, int],
    total: int,
    workers: int | None,
    scheduler: str | None,
    progress: bool,
    stream: TextIO | None,
    save: bool,
    connect_timeout: float,
    worker_timeout: float,
    on_case: CaseListener | None,
) -> int:
    cases_dir, log = out / "cases", out / "log.jsonl"
    if scheduler:
        executor: Any = DaskExecutor(
            scheduler, save, connect_timeout=connect_timeout, worker_timeout=worker_timeout
        )
    else:
        n = min(workers or os.cpu_count() or 1, len(scan.todo))
        executor = InProcess(save) if n == 1 else ProcessPool(n, save)
    pending = (c for i, c in enumerate(spec.iter_cases()) if i in scan.todo)
    in_flight: dict[str, Case] = {}
    computed = 0
    bar = Progress(
        total, initial=scan.done, counts=counts, enabled=progress, stream=stream, desc=spec.name
    )
    failure: BaseException | None = None

    def finished(results: list[tuple[str, Any]]) -> None:
        # Save each finished case at once (atomically), count it, tell the listener.
        nonlocal computed, on_case
        for case_id, payload in results:
            record = _save(cases_dir, log, in_flight.pop(case_id), payload, code, executor.where)
            computed += 1
            counts[record["status"]] += 1
            bar.update(status=record["status"])
            on_case = _notify(on_case, record, cases_dir, counts, total, bar)

    with _Stop(executor) as stop:
        try:
            while stop.signum is None:
                while len(in_flight) < executor.capacity:
                    case = next(pending, None)
                    if case is None:
                        break
                    executor.submit(case.case_id, case.config)
                    in_flight[case.case_id] = case
                if not in_flight:
                    break
                finished(executor.poll(0.2))
            if stop.signum is not None and not isinstance(executor, InProcess):
                finished(executor.poll(0.0))  # cases that finished just before the signal
        except KeyboardInterrupt:
            stop.signum = stop.signum or signal.SIGINT
        except (RunError, OSError) as err:
            failure = err
        finally:
            executor.shutdown(abandon=True)
            bar.close()
    saved = sum(counts.values())
    resume = f"{saved} of {total} cases saved in {out}; re-run the same command to resume"
    if failure is not None:
        if isinstance(failure, OSError):
            raise RunError(f"writing a result in {out} failed: {failure}; {resume}") from None
        raise RunError(f"{failure}; {resume}") from None
    if stop.signum is not None:
        abandoned = len(in_flight)
        bar.write(
            f"interrupted: {saved} of {total} cases saved ({computed} this run), "
            f"{abandoned} running case(s) abandoned"
        )
        raise Interrupted(stop.signum, saved, total)
    return computed
