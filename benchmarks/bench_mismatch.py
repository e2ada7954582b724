"""Benchmarks of the mismatch-study runner: parallel efficiency and the faults of real use.

Sub-commands (each prints its figures and PASS/FAIL against its targets; run with no
argument for all but ``efficiency``):

``efficiency``
    The shipped Monte Carlo study (``studies/configs/monte_carlo.toml``: 100 seeded
    predictor-error draws plus the nominal case, 4 s FEM runs) serially and with one worker
    per core: wall times, per-case cost, parallel efficiency ``T_1 / (n T_n)`` (>= 0.8).
``interrupt``
    The 8-case FEM study (``modes_coupling``) with ``--workers 2 --duration 40`` from the
    CLI; SIGINT to its process group once two cases are saved: the time from the signal
    to the exit (< 3 s), and the cases saved against the cases the workers finished
    before the signal (equal).
``reject``
    A 100 x 100 x 100 grid (10^6 cases) from the CLI: time to the error and the peak
    memory of the process (< 2 s, < 200 MB).
``scheduler``
    ``--scheduler`` at an address where nothing listens: time to the error (the default
    connect timeout is 5 s).
``trajectory``
    The nominal FEM case (4 s): the saved trajectory's size and the cost in run time of
    recording and saving it (beam shapes every 0.02 s), best of 3.

Usage: ``python benchmarks/bench_mismatch.py [efficiency|interrupt|reject|scheduler|trajectory]``
Report ``uptime`` with the figures: the machine may be shared.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "studies" / "configs"


def _verdict(ok: bool) -> str:
    return "PASS" if ok else "FAIL"


def _load() -> str:
    return f"load average {os.getloadavg()[0]:.2f} (1 min), {os.cpu_count()} cores"


def efficiency(workers: int, cases: int) -> None:
    from studies.mismatch import load_study, run_study

    spec = load_study(CONFIGS / "monte_carlo.toml", {"monte_carlo.n_cases": cases})
    n = spec.n_cases
    print(f"efficiency: {spec.name}, {n} cases, FEM, 4 s each; {_load()}")
    times = {}
    for w in (1, workers):
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            results = run_study(spec, Path(tmp) / spec.name, workers=w, progress=False)
            times[w] = time.perf_counter() - t0
            in_case = sum(r["wall_time_s"] for r in results)
        print(
            f"  workers = {w}: wall {times[w]:7.1f} s, {times[w] / n * 1e3:7.1f} ms per case "
            f"(in-case time {in_case:.1f} s), statuses {results.counts}"
        )
    if workers > 1:
        eff = times[1] / (workers * times[workers])
        print(
            f"  speed-up {times[1] / times[workers]:.2f} on {workers} workers, parallel "
            f"efficiency {eff:.2f} (target >= 0.80): {_verdict(eff >= 0.8)}"
        )


def interrupt() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "results"
        cases = out / "modes_coupling" / "cases"
        trace = Path(tmp) / "finished.txt"
        cmd = [sys.executable, "-m", "studies", "mismatch", "modes_coupling", "--out", str(out)]
        cmd += ["--workers", "2", "--duration", "40", "--no-recording", "--quiet"]
        env = dict(os.environ, FLEXLINK_WORKER_LOG=str(trace), RERUN_ANALYTICS="0")
        print(f"interrupt: modes_coupling, 8 FEM cases of 40 s, 2 workers; {_load()}")
        t_start = time.time()
        proc = subprocess.Popen(cmd, cwd=ROOT, env=env, start_new_session=True)
        try:
            while len(list(cases.glob("*.json")) if cases.exists() else []) < 2:
                if proc.poll() is not None or time.time() - t_start > 600:
                    raise SystemExit("the study ended or stalled before two cases were saved")
                time.sleep(0.01)
            time.sleep(1.0)  # both workers are computing a case now
            sent = time.time()
            os.killpg(proc.pid, signal.SIGINT)
            proc.wait(60)
            latency = time.time() - sent
        finally:
            if proc.poll() is None:
                proc.kill()
        saved = {p.stem for p in cases.glob("*.json")}
        lines = trace.read_text().split("\n") if trace.exists() else []
        done = [(ln.split()[0], float(ln.split()[1])) for ln in lines if ln]
        finished = {cid for cid, t in done if t < sent}
        # a case that completes while the run stops (after the signal, before the workers
        # are ended) is saved too: nothing computed is lost, nothing unfinished is saved
        by_exit = {cid for cid, t in done if t < sent + latency}
        print(
            f"  signal {sent - t_start:.1f} s after the start; exit status {proc.returncode} "
            f"after {latency:.2f} s (target < 3 s): {_verdict(latency < 3)}"
        )
        print(
            f"  cases finished before the signal {len(finished)}, saved {len(saved)}, "
            f"finished before the exit {len(by_exit)} (target: every case finished before the "
            f"signal saved, and only finished ones): {_verdict(finished <= saved <= by_exit)}"
        )


def reject() -> None:
    values = ", ".join(f"{v / 1000:.3f}" for v in range(1, 101))
    text = f"""name = "huge"
[grid]
"predictor.errors.bending_stiffness" = [{values}]
"predictor.errors.hub_inertia" = [{values}]
"predictor.errors.torque_constant" = [{values}]
"""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "huge.toml"
        path.write_text(text)
        cmd = [sys.executable, "-m", "studies", "mismatch", str(path), "--out", tmp]
        probe = (
            "import resource, subprocess, sys, time\n"
            "t0 = time.perf_counter()\n"
            "p = subprocess.run(sys.argv[1:], capture_output=True, text=True)\n"
            "dt = time.perf_counter() - t0\n"
            "rss = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024\n"
            "print(f'{dt} {rss} {p.returncode}')\n"
            "print(p.stderr.strip())\n"
        )
        res = subprocess.run(
            [sys.executable, "-c", probe, *cmd], cwd=ROOT, capture_output=True, text=True
        )
        first, message = res.stdout.split("\n", 1)
        dt, rss, code = first.split()
        print(f"reject: a 10^6-case grid from the CLI; {_load()}")
        print(f"  {message.strip()}")
        print(
            f"  exit status {code} after {float(dt):.2f} s (target < 2 s): "
            f"{_verdict(float(dt) < 2)}; peak memory {float(rss):.0f} MB (target < 200 MB): "
            f"{_verdict(float(rss) < 200)}"
        )


def scheduler() -> None:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, "-m", "studies", "mismatch", "modes_coupling", "--out", tmp]
        cmd += ["--scheduler", f"tcp://127.0.0.1:{port}", "--quiet"]
        t0 = time.perf_counter()
        res = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
        dt = time.perf_counter() - t0
    print(f"scheduler: nothing listening at tcp://127.0.0.1:{port}; {_load()}")
    print(f"  {res.stderr.strip()}")
    print(
        f"  exit status {res.returncode} after {dt:.2f} s (connect timeout 5 s, target < 8 s): "
        f"{_verdict(dt < 8)}"
    )


def trajectory() -> None:
    from studies.mismatch import load_study, simulate_case

    run = load_study(CONFIGS / "ei_jh_grid.toml").base
    print(f"trajectory: the nominal FEM case (4 s, 16 elements); {_load()}")
    best = {}
    size = 0
    for save in (False, True, False, True, False, True):
        t0 = time.perf_counter()
        blob = simulate_case(run, save).trajectory
        dt = time.perf_counter() - t0
        best[save] = min(best.get(save, dt), dt)
        if save and blob is not None:
            size = len(blob)
    cost = best[True] - best[False]
    print(
        f"  run without a trajectory {best[False] * 1e3:.0f} ms, with one (shapes every "
        f"0.02 s, .npz bytes) {best[True] * 1e3:.0f} ms: {cost * 1e3:+.0f} ms "
        f"({100 * cost / best[False]:+.1f} %); file {size / 1e3:.0f} kB"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "what",
        nargs="?",
        choices=("efficiency", "interrupt", "reject", "scheduler", "trajectory", "faults"),
        default="faults",
        help="which benchmark (faults: all but efficiency)",
    )
    parser.add_argument("--cases", type=int, default=100, help="Monte Carlo cases (100)")
    parser.add_argument("--workers", type=int, default=os.cpu_count(), help="parallel workers")
    args = parser.parse_args()
    if args.what == "efficiency":
        efficiency(args.workers, args.cases)
        return
    for name in ("reject", "scheduler", "trajectory", "interrupt"):
        if args.what in (name, "faults"):
            globals()[name]()


if __name__ == "__main__":
    main()
