"""What a Rerun recording adds to a run's wall time (issue 5: at most 20 %).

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

Usage: ``python benchmarks/bench_recording.py [--duration 5] [--repeat 5] [--no-fem]``.
"""

from __future__ import annotations

import argparse
import os
import statistics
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


def _simulate(name: str, controller: object, setup: PaperSetup, duration: float) -> Trajectory:
    kind = name.split("/")[0]
    return simulate(
        make_plant(kind, setup),
        controller,  # type: ignore[arg-type]
        setup.reference,
        duration,
        TS,
        shape_interval=SHAPE_INTERVAL if kind == "fem" else None,
    )


def _time_write(path: Path, runs: dict[str, Trajectory], rig: RigSpec, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        write_recording(path, runs, rig, set_point=PaperSetup(rig).set_point_rad)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=5.0, help="run length, s")
    parser.add_argument("--repeat", type=int, default=5, help="writes per run (median)")
    parser.add_argument("--no-fem", action="store_true", help="skip the FEM plant")
    args = parser.parse_args(argv)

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
