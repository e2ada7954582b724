"""Mismatch studies under the faults of real use (issue 9): interrupts, kills, a second run,
a stale lock, bad case files, lost Dask workers and scheduler, bad output folders.

Real processes and signals throughout: the CLI is started as a user would start it, its
workers are found by pid, and every process a test starts is ended by pid when it ends
(:mod:`process_tools`). The cases run on the reduced (linear) truth with long durations
(about 1 s of computing each on a quiet machine), so that cases are running when a signal arrives.
"""

from __future__ import annotations

import errno
import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import psutil
import pytest
from process_tools import ROOT, alive, cli, descendants, end, read_only_folder, run, start, tracked
from process_tools import wait_for as wait_until

from studies.mismatch import (
    read_case_file,
    run_study,
    study_from_dict,
)
from studies.mismatch.lock import FolderLock
from studies.trajectory import Trajectory

SLOW = """
name = "slow"
plant = "reduced"
[manoeuvre]
duration = 40.0
[grid]
"predictor.errors.bending_stiffness" = [-0.3, -0.1, 0.1, 0.3]
"predictor.errors.hub_inertia" = [-0.2, 0.2]
"""

TINY = {
    "name": "tiny",
    "plant": "reduced",
    "manoeuvre": {"duration": 2.0},
    "grid": {"predictor.errors.bending_stiffness": [-0.2, 0.2], "predictor.n_modes": [1, 2]},
}

RECORD_KEYS = {
    "case_id",
    "label",
    "variation",
    "config",
    "status",
    "reason",
    "metrics",
    "wall_time_s",
    "model_version",
    "evaluation",
    "trajectory",
}


def _slow_study(tmp_path: Path) -> Path:
    path = tmp_path / "slow.toml"
    path.write_text(SLOW)
    return path


def _saved(cases: Path) -> set[str]:
    return {p.stem for p in cases.glob("*.json")} if cases.exists() else set()


def _workers_of(pid: int, n: int) -> list:
    """Wait until ``pid`` has ``n`` case workers; return all its descendants then."""
    wait_until(
        lambda: sum("spawn_main" in " ".join(p.cmdline()) for p in descendants(pid)) >= n,
        60,
        f"{n} workers",
    )
    return descendants(pid)


# ----------------------------------------------------------------------------- signals
@pytest.mark.parametrize(
    ("target", "signum", "code"),
    [
        ("group", signal.SIGINT, 130),
        ("parent", signal.SIGINT, 130),
        ("parent", signal.SIGTERM, 143),
        # SLURM, systemd, timeout, Kubernetes: SIGTERM to the whole group (issue 22 item 1).
        # The workers used to die of it and their cases were saved as failed.
        ("group", signal.SIGTERM, 143),
    ],
)
def test_interrupt_saves_every_finished_case_and_leaves_nothing_running(
    tmp_path, target, signum, code
) -> None:
    out = tmp_path / "results"
    cases = out / "slow" / "cases"
    trace = tmp_path / "finished.txt"
    cmd = cli("mismatch", str(_slow_study(tmp_path)), "--out", str(out), "--workers", "2")
    cmd += ["--no-recording"]
    proc = start(cmd, env=dict(os.environ, FLEXLINK_WORKER_LOG=str(trace)))
    with tracked(proc) as seen:
        seen += _workers_of(proc.pid, 2)
        wait_until(lambda: len(_saved(cases)) >= 2, 90, "two saved cases")
        sent = time.time()
        if target == "group":  # Ctrl-C in a terminal: the whole foreground process group
            os.killpg(proc.pid, signum)
        else:
            os.kill(proc.pid, signum)
        _, err = proc.communicate(timeout=30)
        assert proc.returncode == code, err
        # Every worker (and the resource tracker) is gone with the run.
        wait_until(lambda: not alive(seen), 5, "the workers to exit")
    saved = _saved(cases)
    finished = {line.split()[0]: float(line.split()[1]) for line in trace.read_text().splitlines()}
    # Cases saved = cases finished before the signal (the workers' own record of finishing).
    assert {cid for cid, t in finished.items() if t < sent} <= saved <= set(finished)
    assert f"interrupted: {len(saved)} of 9 cases saved" in err
    assert "re-run the same command to resume" in err and "Traceback" not in err
    for cid in saved:  # each saved case is complete: its trajectory was written first
        record, problem = read_case_file(cases / f"{cid}.json")
        assert problem is None and Trajectory.load(cases / record["trajectory"]).time.size > 1
        assert record["status"] != "failed", record["reason"]  # no signal made a failure
    assert not list(cases.glob(".*.tmp"))


@pytest.mark.parametrize(("signum", "code"), [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_the_paper_job_under_a_signal_keeps_its_finished_runs(tmp_path, signum, code) -> None:
    """Issue 22 item 1: under SIGTERM the paper job died with no message and a partial,
    unclosed paper.rrd. Now SIGTERM is Ctrl-C: each finished run is in runs/ and in a valid
    paper.rrd, and the one line says so."""
    out = tmp_path / "paper"
    # Both plants, 30 s runs: the signal lands after the first two runs (the reduced open
    # loop tests, milliseconds each) and well before the FEM's five are done (seconds each);
    # the reduced plant alone ran its whole job (5 runs of 60 s: 3.5 s) before the kill.
    cmd = cli("paper", "--plant", "both", "--duration", "30", "--out", str(out))
    proc = start(cmd)
    with tracked(proc):
        runs = out / "runs"
        wait_until(lambda: runs.exists() and len(list(runs.glob("*.npz"))) >= 2, 120, "2 runs")
        os.killpg(proc.pid, signum)
        _, err = proc.communicate(timeout=60)
    assert proc.returncode == code, err
    finished = sorted(p.stem for p in runs.glob("*.npz"))
    assert 2 <= len(finished) < 10  # per plant: 2 open loop, the MPC, the PI and the PD
    assert "Traceback" not in err
    line = err.strip().splitlines()[-1]
    assert line == (
        f"interrupted by {signal.Signals(signum).name} after {len(finished)} of 10 runs: "
        f"{out / 'paper.rrd'} and {runs} hold the {len(finished)} finished run(s); the "
        "figures and summary were not written (re-run the command for them)"
    )
    for name in finished:
        assert Trajectory.load(runs / f"{name}.npz").completed
    assert not (out / "summary.json").exists()
    rerun = Path(sys.executable).with_name("rerun")
    verify = run([str(rerun), "rrd", "verify", str(out / "paper.rrd")])
    assert verify.returncode == 0, verify.stderr  # a closed, valid recording


def test_sigkill_of_the_runner_leaves_no_orphans(tmp_path) -> None:
    out = tmp_path / "results"
    cmd = cli("mismatch", str(_slow_study(tmp_path)), "--out", str(out), "--workers", "2")
    proc = start([*cmd, "--quiet", "--no-recording"])
    with tracked(proc) as seen:
        seen += _workers_of(proc.pid, 2)  # the two workers and the resource tracker
        assert len(seen) >= 3
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
        wait_until(lambda: not alive(seen), 5, "the orphaned workers to exit")


# ----------------------------------------------------------------------------- the lock
def test_a_second_run_on_the_folder_refuses_and_a_killed_runs_lock_does_not_block(
    tmp_path,
) -> None:
    out = tmp_path / "results"
    study = str(_slow_study(tmp_path))
    first = start(cli("mismatch", study, "--out", str(out), "--workers", "1", "--quiet"))
    with tracked(first):
        lock = out / "slow" / ".lock"
        wait_until(
            lambda: lock.exists() and FolderLock(lock.parent).holder().get("pid") == first.pid,
            60,
            "the first run's lock",
        )
        second = subprocess.run(
            cli("mismatch", study, "--out", str(out), "--quiet"),
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=60,
            check=False,
        )
        assert second.returncode == 1
        assert (
            f"error: {out / 'slow'} is in use by another run (pid {first.pid} on" in second.stderr
        )
        assert second.stderr.count("\n") == 1  # that line only: nothing was computed
        first.send_signal(signal.SIGKILL)
        first.wait(10)
    assert lock.exists()  # the killed run's lock file is left behind ...
    third = run(  # ... and does not block: same folder, a quick variant
        cli("mismatch", study, "--out", str(out), "--duration", "1", "--quiet", "--no-recording"),
        timeout=120,
    )
    assert third.returncode == 0, third.stderr


def test_run_study_refuses_a_locked_folder(tmp_path) -> None:
    spec = study_from_dict(TINY)
    out = tmp_path / "tiny"
    out.mkdir()
    with FolderLock(out), pytest.raises(RuntimeError, match=f"pid {os.getpid()}"):
        run_study(spec, out, workers=1, progress=False)
    assert not (out / "cases").exists()


# ----------------------------------------------------------------------------- case files
def test_bad_case_files_are_named_and_recomputed(tmp_path, capsys) -> None:
    spec = study_from_dict(TINY)
    out = tmp_path / "tiny"
    run_study(spec, out, workers=1, progress=False)
    ids = [c.case_id for c in spec.cases()]
    cases = out / "cases"
    (cases / f"{ids[0]}.json").write_text("[1, 2, 3]")
    record = json.loads((cases / f"{ids[1]}.json").read_text())
    del record["status"]
    (cases / f"{ids[1]}.json").write_text(json.dumps(record))
    (cases / f"{ids[2]}.json").write_bytes(b'{"case_id": "\xff\xfe"}')
    record = json.loads((cases / f"{ids[3]}.json").read_text())
    del record["metrics"]  # was accepted as ok with a blank row
    (cases / f"{ids[3]}.json").write_text(json.dumps(record))
    (cases / f"{ids[4]}.npz").unlink()  # a result whose trajectory is gone
    capsys.readouterr()
    results = run_study(spec, out, workers=1, progress=False)
    err = capsys.readouterr().err
    problems = (
        "is not a JSON object (a list)",
        "has no 'status'",
        "is not UTF-8 text (invalid start byte at byte 13)",
        "has no 'metrics'",
        f"names a trajectory '{ids[4]}.npz' that is missing",
    )
    for cid, problem in zip(ids, problems, strict=True):
        assert f"warning: {cases / (cid + '.json')} {problem}; recomputing the case" in err
    assert results.computed == 5 and results.counts["ok"] == 5
    for cid in ids:
        assert read_case_file(cases / f"{cid}.json")[1] is None
    assert len(list(cases.glob("*.json.bad"))) == 5  # kept aside, not deleted


def test_every_case_saves_its_trajectory_beside_its_result(tmp_path) -> None:
    spec = study_from_dict(TINY)
    out = tmp_path / "tiny"
    results = run_study(spec, out, workers=2, progress=False)
    assert len(results) == 5
    study = json.loads((out / "study.json").read_text())
    assert study["format"] == "flexlink-mpc study v2" and study["n_cases"] == 5
    assert study["varied_keys"] == list(TINY["grid"]) and "cases" not in study
    assert study["case_ids"] == [c.case_id for c in spec.iter_cases()]  # the membership
    for record in results:
        stored = json.loads((out / "cases" / f"{record['case_id']}.json").read_text())
        assert set(stored) == RECORD_KEYS and stored["trajectory"] == f"{record['case_id']}.npz"
        traj = Trajectory.load(out / "cases" / stored["trajectory"])
        peak = float(np.max(np.abs(traj.tip_deflection)))
        assert peak == stored["metrics"]["peak_tip_deflection_m"]  # the run the metrics are of
        assert "predicted_outputs" in traj.record and traj.time[-1] == pytest.approx(2.0)
    other = tmp_path / "without"
    run_study(spec, other, workers=1, progress=False, save_trajectories=False)
    assert not list((other / "cases").glob("*.npz"))
    assert all(r["trajectory"] is None for r in run_study(spec, other, progress=False))


def test_fem_cases_record_beam_shapes_every_20_ms(tmp_path) -> None:
    spec = study_from_dict({"name": "fem", "manoeuvre": {"duration": 0.3}})
    (record,) = run_study(spec, tmp_path / "fem", workers=1, progress=False)
    traj = Trajectory.load(tmp_path / "fem" / "cases" / record["trajectory"])
    assert traj.beam_shapes.shape[0] == 16 and traj.beam_shapes.shape[2] == 2
    assert np.allclose(np.diff(traj.shape_time), 0.02)


def test_a_worker_that_dies_records_its_case_failed(tmp_path, monkeypatch) -> None:
    # A case that kills its worker process (as a segfault in a solver would): the case is
    # recorded failed with how the worker ended, and the other cases run.
    spec = study_from_dict(TINY)
    victim = spec.cases()[1]
    out = tmp_path / "tiny"
    monkeypatch.setenv("FLEXLINK_TEST_KILL_CASE", victim.case_id)
    script = (
        "import os, signal, sys\n"
        "import studies.mismatch.case as case\n"
        "real = case._simulate\n"
        "def run(spec, shape_interval):\n"
        "    if spec.run_id() == os.environ['FLEXLINK_TEST_KILL_CASE']:\n"
        "        os.kill(os.getpid(), signal.SIGKILL)\n"
        "    return real(spec, shape_interval)\n"
        "case._simulate = run\n"
        "from studies.mismatch import study_from_dict, run_study\n"
        f"spec = study_from_dict({TINY!r})\n"
        f"r = run_study(spec, {str(out)!r}, workers=2, progress=False)\n"
        "print(r.counts)\n"
    )
    # The patch must reach the spawned workers: they import it through sitecustomize.
    site = tmp_path / "site"
    site.mkdir()
    (site / "sitecustomize.py").write_text(script.split("from studies.mismatch")[0])
    env = dict(os.environ, PYTHONPATH=f"{site}{os.pathsep}{os.environ.get('PYTHONPATH', '')}")
    proc = subprocess.run(
        [sys.executable, "-c", script],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    assert "{'ok': 4, 'unstable': 0, 'failed': 1}" in proc.stdout
    record, _ = read_case_file(out / "cases" / f"{victim.case_id}.json")
    assert record["status"] == "failed"
    assert "ended by signal SIGKILL while running this case" in record["reason"]


# ----------------------------------------------------------------------------- folders
def test_output_folders_that_cannot_be_used_are_one_line_errors(tmp_path, capsys) -> None:
    from studies.cli import main

    study = tmp_path / "tiny.toml"
    study.write_text('name = "tiny"\nplant = "reduced"\n[manoeuvre]\nduration = 1.0\n')
    (tmp_path / "file").write_text("x")
    (tmp_path / "r1").mkdir()
    (tmp_path / "r1" / "tiny").write_text("x")  # <out>/<study> is a file
    (tmp_path / "r2" / "tiny").mkdir(parents=True)
    (tmp_path / "r2" / "tiny" / "cases").write_text("x")  # <out>/<study>/cases is a file
    for out, message in (
        (tmp_path / "file", f"--out: {tmp_path / 'file'} is a file, not a folder"),
        (
            tmp_path / "file" / "sub",
            f"--out: {tmp_path / 'file' / 'sub'} cannot be a folder: {tmp_path / 'file'} is a file",
        ),
        (tmp_path / "r1", f"--out: {tmp_path / 'r1' / 'tiny'} is a file, not a folder"),
        (tmp_path / "r2", f"out_dir: {tmp_path / 'r2' / 'tiny' / 'cases'} is a file"),
    ):
        assert main(["mismatch", str(study), "--out", str(out), "--quiet"]) == 2
        err = capsys.readouterr().err
        assert err.startswith(f"error: {message}") and err.count("\n") == 1, err
    with read_only_folder(tmp_path) as folder:
        assert main(["mismatch", str(study), "--out", str(folder), "--quiet"]) == 2
        assert capsys.readouterr().err.startswith(f"error: --out: cannot write in {folder}")


@pytest.mark.parametrize("command", ["paper", "mismatch"])
def test_an_empty_out_is_refused_not_the_current_folder(tmp_path, monkeypatch, capsys, command):
    """Issue 22 item 12: --out "" wrote into the current folder (Path("") is ".")."""
    from fem_plant.errors import InputError
    from fem_plant.rig import RigSpec
    from studies.cli import main
    from studies.mismatch import run_study, study_from_dict
    from studies.paper import PaperSetup, run_paper

    monkeypatch.chdir(tmp_path)
    args = ["paper"] if command == "paper" else ["mismatch", "modes_coupling"]
    for empty in ("", " "):
        with pytest.raises(SystemExit) as stop:
            main([*args, "--out", empty, "--quiet"])
        assert stop.value.code == 2
        err = capsys.readouterr().err
        assert f"error: argument --out: must name a folder, got {empty!r}" in err
    with pytest.raises(InputError, match=r"^out_dir: must name a folder, got ''"):
        if command == "paper":
            run_paper(PaperSetup(RigSpec.paper()), "", quiet=True)
        else:
            run_study(study_from_dict({"name": "x", "plant": "reduced"}), "", progress=False)
    assert list(tmp_path.iterdir()) == []


class _FullDisk:
    """``open`` for studies.outdir: files open, but writing to one named ``name`` fails as a
    full disk does (ENOSPC from write, which names no file)."""

    def __init__(self, name: str) -> None:
        self.name = name

    def __call__(self, path, mode="r", *args, **kwargs):
        handle = open(path, mode, *args, **kwargs)  # closed by the caller
        if self.name not in str(path) or "w" not in mode:
            return handle

        class Full:
            def __enter__(self):
                return self

            def __exit__(self, *exc):
                handle.close()

            def write(self, data):
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

        return Full()


@pytest.mark.parametrize("where", ["study.json", "report.md"])
def test_a_full_disk_on_resume_or_in_the_report_names_the_file_and_the_saved_cases(
    tmp_path, capsys, monkeypatch, where
) -> None:
    """Issue 22 item 11: a full disk on resume or while the report was written printed
    `error: [Errno 28] No space left on device` without the path or the saved cases."""
    import studies.outdir
    from studies.cli import main

    study = tmp_path / "tiny.toml"
    study.write_text(
        'name = "tiny"\nplant = "reduced"\n[manoeuvre]\nduration = 1.0\n'
        '[grid]\n"predictor.errors.hub_inertia" = [-0.1, 0.1]\n'
    )
    out = tmp_path / "r"
    cmd = ["mismatch", str(study), "--out", str(out), "--quiet", "--no-recording"]
    assert main(cmd) == 0
    capsys.readouterr()
    monkeypatch.setattr(studies.outdir, "open", _FullDisk(where), raising=False)
    assert main(cmd) == 1
    err = capsys.readouterr().err
    folder = out / "tiny"
    full = f"cannot write {folder / where}: No space left on device"
    if where == "study.json":
        expected = (
            f"error: {full}; 3 of 3 cases saved in {folder}; free space and re-run the same "
            "command to resume\n"
        )
    else:
        expected = (
            f"error: writing the report failed: {full}; all 3 cases are saved in {folder}; "
            "free space and re-run the same command to write it (nothing is computed again)\n"
        )
    assert err == expected
    assert not list(folder.glob(".*.tmp"))  # the partial write is gone
    monkeypatch.undo()
    assert main(cmd) == 0  # space again: the same command finishes, nothing recomputed
    assert (folder / "report.md").is_file()


# ----------------------------------------------------------------------------- dask
def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _dask(*args: str) -> subprocess.Popen:
    """``dask scheduler ...`` or ``dask worker ...`` (the installed command)."""
    return start([str(Path(sys.executable).with_name("dask")), *args])


def _scheduler_and_worker() -> tuple[str, subprocess.Popen, subprocess.Popen]:
    distributed = pytest.importorskip("distributed")
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    scheduler = _dask("scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard")
    worker = _dask("worker", address, "--nworkers", "1", "--nthreads", "1", "--no-dashboard")
    try:
        with distributed.Client(address, timeout=30) as client:
            client.wait_for_workers(1, timeout=60)
    except BaseException:
        end([*descendants(worker.pid), *descendants(scheduler.pid)])
        for p in (worker, scheduler):
            p.kill()
            p.communicate()
        raise
    return address, scheduler, worker


def test_an_unreachable_scheduler_fails_after_the_connect_timeout(tmp_path) -> None:
    pytest.importorskip("distributed")
    address = f"tcp://127.0.0.1:{_free_port()}"  # nothing listens there
    proc = subprocess.run(
        [
            *cli("mismatch", str(_slow_study(tmp_path)), "--out", str(tmp_path / "r"), "--quiet"),
            "--scheduler",
            address,
            "--connect-timeout",
            "1",
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert proc.returncode == 1
    assert proc.stderr == (
        f"error: scheduler {address}: no Dask scheduler answered within 1 s (OSError); "
        "start one (dask scheduler) or check the address\n"
    )


@pytest.mark.parametrize("address", ["tcp://127.0.0.1", "foo://127.0.0.1:8786", "not a url"])
def test_a_malformed_scheduler_address_is_an_input_error_before_anything_is_written(
    tmp_path, address
) -> None:
    """Issue 22 item 5: these gave two tracebacks after 12-13 s, exit 1, with study.json and
    cases/ already written."""
    out = tmp_path / "r"
    cmd = cli("mismatch", str(_slow_study(tmp_path)), "--out", str(out), "--quiet")
    proc = run([*cmd, "--scheduler", address])
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.startswith(f"error: scheduler: {address!r} is not a Dask scheduler")
    assert proc.stderr.count("\n") == 1 and not out.exists()


def test_the_scheduler_check_agrees_with_dasks_own_parse() -> None:
    """Reference: distributed's address parser. What the check accepts, Dask reads as the
    same host and port; what Dask cannot read, the check refuses (it also refuses an empty
    host and a port out of range, which Dask parses and then fails to connect to)."""
    from distributed.comm.addressing import get_address_host_port

    from fem_plant.errors import InputError
    from studies.mismatch.pool import check_scheduler

    good = ["127.0.0.1:8786", "tcp://127.0.0.1:8786", "tcp://[::1]:8786", "tls://a.b:1",
            "ws://host:80"]
    for address in good:
        assert check_scheduler(address) == address
        host, port = get_address_host_port(address)
        assert host and 1 <= port <= 65535
    for address in ["tcp://127.0.0.1", "foo://h:1", "not a url", "h:", "tcp://"]:
        with pytest.raises(ValueError):
            get_address_host_port(address)
        with pytest.raises(InputError, match="is not a Dask scheduler address"):
            check_scheduler(address)
    for address in ["tcp://:8786", "tcp://h:99999", "tcp://h:0", 8786]:
        with pytest.raises(InputError, match="is not a Dask scheduler address"):
            check_scheduler(address)


@pytest.mark.parametrize("lose", ["workers", "scheduler"])
def test_a_lost_cluster_stops_the_study_and_keeps_every_finished_case(tmp_path, lose) -> None:
    address, scheduler, worker = _scheduler_and_worker()
    out = tmp_path / "results"
    cases = out / "slow" / "cases"
    cmd = cli("mismatch", str(_slow_study(tmp_path)), "--out", str(out), "--no-recording")
    run = start([*cmd, "--scheduler", address, "--worker-timeout", "3"])
    with tracked(scheduler) as seen, tracked(worker), tracked(run):
        seen += descendants(worker.pid)
        wait_until(lambda: len(_saved(cases)) >= 1, 90, "a saved case")
        victim = worker if lose == "workers" else scheduler
        end([*descendants(victim.pid), psutil.Process(victim.pid)])
        _, err = run.communicate(timeout=60)
    saved = len(_saved(cases))
    assert run.returncode == 1
    expected = (
        f"no Dask worker connected to {address} for 3 s"
        if lose == "workers"
        else f"lost the Dask scheduler at {address}"
    )
    assert expected in err, err
    assert f"{saved} of 9 cases saved in {out / 'slow'}; re-run the same command to resume" in err
    assert "Traceback" not in err


def test_the_log_is_strict_json_when_a_worker_dies(tmp_path) -> None:
    """Issue 22 item 15: a case whose worker died has no wall time, and log.jsonl held
    `"wall_time_s": NaN`, which strict JSON parsers reject. Now null."""
    from studies.mismatch.pool import Lost

    def strict(token: str) -> None:
        raise ValueError(f"not JSON: {token}")

    def dies(run, save):  # what a pool hands back for a worker killed mid-case
        return Lost("worker process 1234 ended by signal SIGKILL while running this case")

    spec = study_from_dict(TINY)
    out = tmp_path / "tiny"
    results = run_study(spec, out, workers=1, progress=False, case_function=dies)
    assert results.counts["failed"] == spec.n_cases
    lines = (out / "log.jsonl").read_text().splitlines()
    entries = [json.loads(line, parse_constant=strict) for line in lines]
    assert len(entries) == spec.n_cases
    assert all(e["wall_time_s"] is None and e["status"] == "failed" for e in entries)
