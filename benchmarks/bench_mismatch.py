"""Benchmark: a 100-case mismatch study on the FEM truth, serial vs all cores.

Runs the shipped Monte Carlo study (``studies/configs/monte_carlo.toml``: 100 seeded
predictor-error draws plus the nominal case, the paper's 57 degree move, 4 s each, FEM at
its default mesh) twice into fresh folders: once with one worker process and once with
one per core, and prints the wall times, the per-case cost and the parallel efficiency
``T_1 / (n_workers * T_n)`` (target: at least 0.8 on 2 cores).

Usage: ``python benchmarks/bench_mismatch.py [--cases N] [--workers N]``
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from studies.mismatch import load_study, run_study

STUDY = Path(__file__).parents[1] / "studies" / "configs" / "monte_carlo.toml"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=100, help="Monte Carlo cases (100)")
    parser.add_argument("--workers", type=int, default=os.cpu_count(), help="parallel workers")
    args = parser.parse_args()
    spec = load_study(STUDY, {"monte_carlo.n_cases": args.cases})
    n = len(spec.cases())
    print(
        f"study {spec.name}: {n} cases on the {spec.base['plant']} truth, "
        f"{spec.base['manoeuvre']['duration']} s each; {os.cpu_count()} cores"
    )
    times = {}
    statuses = {}
    for workers in (1, args.workers):
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            results = run_study(spec, Path(tmp) / spec.name, workers=workers, progress=False)
            times[workers] = time.perf_counter() - t0
            statuses[workers] = {
                s: sum(r["status"] == s for r in results) for s in ("ok", "unstable", "failed")
            }
            in_case = sum(r["wall_time_s"] for r in results)
        print(
            f"workers = {workers}: wall {times[workers]:7.1f} s, "
            f"{times[workers] / n * 1e3:7.1f} ms per case (in-case time {in_case:.1f} s), "
            f"statuses {statuses[workers]}"
        )
    if args.workers > 1:
        efficiency = times[1] / (args.workers * times[args.workers])
        print(
            f"speed-up {times[1] / times[args.workers]:.2f} on {args.workers} workers, "
            f"parallel efficiency {efficiency:.2f} (target >= 0.80)"
        )


if __name__ == "__main__":
    main()
