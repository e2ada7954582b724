"""What a Rerun recording adds to a run's wall time: written at the end (issue 5: at most
20 %), and streamed live while the run is computed (issue 11: at most 10 %).

For each typical run (5 s at Ts = 0.01 s): the wall time of ``simulate()`` and the time
``write_recording()`` takes to write that run's ``.rrd``, and their ratio. Runs:

- ``reduced/open_loop_motor``: the paper's 4-mode LinearPlant, 40 V motor step (OpenLoop);
- ``reduced/mpc``: the same plant under the paper's MPC (p = 70, m = 5), when ``mpc`` imports;
- ``fem/open_loop_motor``: the FEM plant, beam shapes every 0.02 s, when ``fem_plant.FemPlant``
  imports;
- ``fem/mpc``: the FEM plant under the MPC (shapes every 0.02 s), when both import.

Then the reduced runs, and all runs, in one recording each (what ``python -m studies paper``
writes for ``--plant reduced`` and by default) against the sum of their simulation times.
The first ``write_recording`` in a process also pays Rerun's lazy module imports and sink
start-up (a few tenths of a second, once); it is reported on its own line ("first write"),
and the per-run figures are the median of ``--repeat`` writes after it.

Streaming (``--stream``, issue 11): each run computed plainly and computed while it streams
(``RecordingSession.live`` as ``simulate``'s ``on_sample`` hook, then ``add``) to an
``.rrd`` file and a Rerun gRPC server this script starts on 127.0.0.1 (``rerun
--serve-grpc``: the SDK's whole cost, encoding and sending, without a renderer competing
for the cores; ``--viewer`` streams to a headless viewer instead), the two interleaved
``--repeat`` times, medians compared. The session's opening and closing (once per job)
are reported apart. "+file" is the plain run followed by ``write_recording`` of it (what a
run cost with its recording before streaming); "CPU" compares the process's CPU time (all
threads) of the whole streamed session, opening and closing included, with the plain
run's, a measure the other processes of a shared machine disturb less than wall time.
Then the paper job (both plants; it writes ``paper.rrd`` either way) with and without
``connect`` to that server, and the shipped 8-case ``modes_coupling`` study on the FEM
(one worker) with and without ``--connect`` (each case's metrics and trajectory streamed
as it finishes). PASS when the overhead of every run of 0.5 s or more, and of
the paper job, is at most 10 %; for shorter runs (the reduced plant) the absolute cost is
printed.

Usage: ``python benchmarks/bench_recording.py [--duration 5] [--repeat 5] [--no-fem]
[--stream [--viewer]]``.
"""

from __future__ import annotations

import argparse
import os
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

os.environ.setdefault("RERUN_ANALYTICS", "0")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from fem_plant.rig import RigSpec
from studies.harness import OpenLoop, simulate
from studies.paper import PaperSetup, make_paper_controllers, make_plant
from studies.recording import write_recording
from studies.trajectory import Trajectory

TS = 0.01
SHAPE_INTERVAL = 0.02


def _fem_available() -> bool:
    try:
        from fem_plant import FemPlant  # noqa: F401
    except ImportError:
        return False
    return True


def _mpc_available() -> bool:
    try:
        from mpc import LinearMPC  # noqa: F401
    except ImportError:
        return False
    return True


def _cases(setup: PaperSetup, fem: bool) -> dict[str, Callable[[], object]]:
    """Run name -> controller factory, for the runs this machine can make."""
    motor = OpenLoop(lambda t: [40.0, 0.0], TS)
    cases: dict[str, Callable[[], object]] = {"reduced/open_loop_motor": lambda: motor}
    mpc = _mpc_available()
    if mpc:
        cases["reduced/mpc"] = lambda: make_paper_controllers(setup)["mpc"]
    if fem and _fem_available():
        cases["fem/open_loop_motor"] = lambda: OpenLoop(lambda t: [40.0, 0.0], TS)
        if mpc:
            cases["fem/mpc"] = lambda: make_paper_controllers(setup)["mpc"]
    return cases


def _simulate(
    name: str, controller: object, setup: PaperSetup, duration: float, on_sample=None
) -> Trajectory:
    kind = name.split("/")[0]
    return simulate(
        make_plant(kind, setup),
        controller,  # type: ignore[arg-type]
        setup.reference,
        duration,
        TS,
        shape_interval=SHAPE_INTERVAL,
        on_sample=on_sample,
    )


def _time_write(path: Path, runs: dict[str, Trajectory], rig: RigSpec, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        write_recording(path, runs, rig, set_point=PaperSetup(rig).set_point_rad)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


STREAM_TARGET = 0.10


class _GrpcServer:
    """``rerun --serve-grpc`` on a free 127.0.0.1 port, ended with its process group."""

    def __init__(self) -> None:
        with socket.socket() as sock:
            sock.bind(("127.0.0.1", 0))
            self.port = sock.getsockname()[1]
        rerun = Path(sys.executable).with_name("rerun")
        self.proc = subprocess.Popen(
            [str(rerun), "--serve-grpc", "--port", str(self.port), "--bind", "127.0.0.1"],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            start_new_session=True,
        )
        self.url = f"rerun+http://127.0.0.1:{self.port}/proxy"
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            with socket.socket() as sock:
                if sock.connect_ex(("127.0.0.1", self.port)) == 0:
                    return
            time.sleep(0.1)
        self.close()
        raise RuntimeError("rerun --serve-grpc did not start")

    def close(self) -> None:
        try:
            os.killpg(self.proc.pid, signal.SIGTERM)
        except ProcessLookupError:
            pass
        self.proc.wait(timeout=10)


def _stream(args: argparse.Namespace) -> int:
    """Streaming overhead per run and for the paper job (see the module docstring)."""
    from studies.paper import run_paper
    from studies.recording import RecordingSession

    rig = RigSpec.paper()
    setup = PaperSetup(rig)
    if args.viewer:
        from studies.recording.viewer import HeadlessViewer

        server = HeadlessViewer()
    else:
        server = _GrpcServer()
    url, ok = server.url, True
    print(f"streaming to {'a headless viewer' if args.viewer else 'rerun --serve-grpc'} at {url}")
    print(
        f"{'run':<24} {'plain s':>8} {'+file s':>8} {'streamed s':>10} {'overhead':>9}"
        f" {'vs +file':>9} {'CPU':>9}  target <= {STREAM_TARGET:.0%}"
    )
    import rerun as rr

    try:
        with tempfile.TemporaryDirectory() as tmp:
            opening = []
            for name, make_controller in _cases(setup, fem=not args.no_fem).items():
                plain, filed, streamed, cpu_plain, cpu_streamed = [], [], [], [], []
                for i in range(args.repeat):
                    c0 = time.process_time()
                    t0 = time.perf_counter()
                    traj = _simulate(name, make_controller(), setup, args.duration)
                    plain.append(time.perf_counter() - t0)
                    cpu_plain.append(time.process_time() - c0)
                    write_recording(Path(tmp) / f"f{i}.rrd", {name: traj}, rig)
                    filed.append(time.perf_counter() - t0)
                    c0 = time.process_time()
                    t0 = time.perf_counter()
                    session = RecordingSession(
                        Path(tmp) / f"{i}.rrd", rig, sinks=[rr.GrpcSink(url)], plan=[name]
                    )
                    t1 = time.perf_counter()
                    traj = _simulate(
                        name,
                        make_controller(),
                        setup,
                        args.duration,
                        on_sample=session.live(name),
                    )
                    session.add(name, traj)
                    t2 = time.perf_counter()
                    session.close()
                    cpu_streamed.append(time.process_time() - c0)
                    streamed.append(t2 - t1)
                    opening.append(t1 - t0 + time.perf_counter() - t2)
                a, b = statistics.median(plain), statistics.median(streamed)
                f = statistics.median(filed)
                # Sub-0.5 s runs (the reduced plant): the fixed cost of sending the run's
                # data dominates; reported, not judged (the paper job below includes them).
                judged = a >= 0.5
                if judged:
                    ok &= b / a - 1 <= STREAM_TARGET
                verdict = (
                    ("PASS" if b / a - 1 <= STREAM_TARGET else "FAIL")
                    if judged
                    else (f"n/a ({1e3 * (b - a):+.0f} ms)")
                )
                cpu = statistics.median(cpu_streamed) / statistics.median(cpu_plain) - 1
                print(
                    f"{name:<24} {a:>8.3f} {f:>8.3f} {b:>10.3f} {b / a - 1:>8.1%}"
                    f" {b / f - 1:>8.1%} {cpu:>9.1%}  {verdict}"
                )
            print(
                f"opening and closing a session (once per job, fitted blueprint, flush): "
                f"median {statistics.median(opening):.3f} s"
            )
            plain, streamed = [], []
            # At least 3 interleaved pairs: one pair of these 4-6 s jobs on a shared machine
            # has read anything from -5 % to +27 % (a median of 4 pairs: +0.6 %).
            for i in range(max(3, args.repeat // 2)):
                t0 = time.perf_counter()
                run_paper(setup, Path(tmp) / f"p{i}", quiet=True)
                plain.append(time.perf_counter() - t0)
                t0 = time.perf_counter()
                run_paper(setup, Path(tmp) / f"s{i}", quiet=True, connect=url)
                streamed.append(time.perf_counter() - t0)
            a, b = statistics.median(plain), statistics.median(streamed)
            ok &= b / a - 1 <= STREAM_TARGET
            verdict = "PASS" if b / a - 1 <= STREAM_TARGET else "FAIL"
            print(
                f"{'paper job, --connect':<24} {a:>8.3f} {'':>8} {b:>10.3f} {b / a - 1:>8.1%}"
                f" {'':>9}  {verdict}"
            )
            if not args.no_fem:
                a, b = _study_stream(Path(tmp), url, max(1, args.repeat // 2))
                ok &= b / a - 1 <= STREAM_TARGET
                verdict = "PASS" if b / a - 1 <= STREAM_TARGET else "FAIL"
                print(
                    f"{'modes_coupling, --connect':<24} {a:>8.3f} {'':>8} {b:>10.3f}"
                    f" {b / a - 1:>8.1%} {'':>9}  {verdict}"
                )
    finally:
        server.close()
    print(f"streaming overhead <= {STREAM_TARGET:.0%}: {'PASS' if ok else 'FAIL'}")
    print(f"machine load (1, 5, 15 min): {', '.join(f'{x:.2f}' for x in os.getloadavg())}")
    return 0 if ok else 1


def _study_stream(tmp: Path, url: str, repeat: int) -> tuple[float, float]:
    """Median wall time of the shipped 8-case ``modes_coupling`` study on the FEM (4 s
    cases, one worker, no report recording) without and with ``--connect url``, interleaved;
    each run in a fresh folder so every case is computed."""
    from studies.cli import main as cli

    plain, streamed = [], []
    for i in range(repeat):
        for folder, extra, times in (("m", [], plain), ("n", ["--connect", url], streamed)):
            argv = ["mismatch", "modes_coupling", "--out", str(tmp / f"{folder}{i}")]
            t0 = time.perf_counter()
            status = cli([*argv, "--workers", "1", "--quiet", "--no-recording", *extra])
            times.append(time.perf_counter() - t0)
            if status != 0:
                raise RuntimeError(f"the study failed (exit {status})")
    return statistics.median(plain), statistics.median(streamed)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=5.0, help="run length, s")
    parser.add_argument("--repeat", type=int, default=5, help="writes per run (median)")
    parser.add_argument("--no-fem", action="store_true", help="skip the FEM plant")
    parser.add_argument("--stream", action="store_true", help="measure live streaming")
    parser.add_argument("--viewer", action="store_true", help="stream to a headless viewer")
    args = parser.parse_args(argv)
    if args.stream:
        return _stream(args)

    rig = RigSpec.paper()
    setup = PaperSetup(rig)
    runs: dict[str, Trajectory] = {}
    sim_time: dict[str, float] = {}
    for name, make_controller in _cases(setup, fem=not args.no_fem).items():
        controller = make_controller()
        t0 = time.perf_counter()
        traj = _simulate(name, controller, setup, args.duration)
        sim_time[name] = time.perf_counter() - t0
        runs[name] = traj
        if traj.error is not None:
            print(f"note: {name} stopped early: {traj.error}", file=sys.stderr)

    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        first_name = next(iter(runs))
        t0 = time.perf_counter()
        write_recording(out / "first.rrd", {first_name: runs[first_name]}, rig)
        first = time.perf_counter() - t0

        print(
            f"{'run':<24} {'samples':>7} {'shapes':>6} {'simulate s':>11} "
            f"{'record s':>9} {'ratio':>7}  {'rrd MiB':>7}"
        )
        for name, traj in runs.items():
            path = out / f"{name.replace('/', '_')}.rrd"
            rec = _time_write(path, {name: traj}, rig, args.repeat)
            size = path.stat().st_size / 2**20
            print(
                f"{name:<24} {len(traj.sample_time):>7d} {len(traj.shape_time):>6d} "
                f"{sim_time[name]:>11.3f} {rec:>9.3f} {rec / sim_time[name]:>6.1%}  {size:>7.2f}"
            )
        groups = {"reduced runs, one .rrd": "reduced/", "all runs, one .rrd": ""}
        for label, prefix in groups.items():
            group = {k: v for k, v in runs.items() if k.startswith(prefix)}
            path = out / "group.rrd"
            rec = _time_write(path, group, rig, args.repeat)
            total = sum(sim_time[k] for k in group)
            print(
                f"{label:<24} {'':>7} {'':>6} {total:>11.3f} {rec:>9.3f} "
                f"{rec / total:>6.1%}  {path.stat().st_size / 2**20:>7.2f}"
            )
        print(f"first write in this process (lazy imports, sink start-up): {first:.3f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
