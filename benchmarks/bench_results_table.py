"""Benchmark: loading a study of 10^4 cases as one table (target: under 1 s).

Writes a synthetic results folder of N case files in the runner's layout (a Monte Carlo
study of 8 relative errors: study.json and cases/<id>.json with a full configuration,
status and all metrics; 2 % unstable, 1 % failed), then times, each the best of
``--repeat`` runs (first-run file-system effects removed, the page cache warm):

* ``load_results`` from the case files (no results.parquet yet: N JSON files read);
* ``write_tables`` (the same read, plus writing results.parquet and cases.csv);
* ``load_results`` again: the parquet is up to date, so it is read instead of the files
  (what the report and an analysis session do);
* ``load_results`` of a copy without ``cases/`` (a shipped docs/studies folder).

Target: the up-to-date load of 10^4 cases under 1 s (PASS/FAIL printed). The JSON path is
printed too. Usage: ``python benchmarks/bench_results_table.py [--cases N] [--repeat R]``
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from studies.metrics import metric_units
from studies.mismatch import load_results, write_tables
from studies.run import RunSpec

ERRORS = (
    "bending_stiffness",
    "beam_density",
    "hub_inertia",
    "hub_friction",
    "torque_constant",
    "damping_ratio",
    "actuator_coefficient",
    "sensor_coefficient",
)
TARGET_S = 1.0


def synthetic_study(out: Path, n: int, seed: int = 0) -> None:
    """A results folder of ``n`` cases with random errors, statuses and metrics."""
    rng = np.random.default_rng(seed)
    keys = [f"predictor.errors.{e}" for e in ERRORS]
    (out / "cases").mkdir(parents=True)
    study = {
        "format": "flexlink-mpc study v2",
        "name": "synthetic",
        "description": "synthetic results for the load benchmark",
        "base": RunSpec().to_dict(),
        "grid": {},
        "monte_carlo": {
            "n_cases": n - 1,
            "seed": seed,
            "distributions": {k: {"kind": "normal", "std": 0.1} for k in keys},
        },
        "metrics": ["residual_vibration_m", "settling_time_s"],
        "varied_keys": keys,
        "n_cases": n,
    }
    (out / "study.json").write_text(json.dumps(study, indent=1))
    for i in range(n):
        cid = f"{i:012x}"
        errors = {} if i == 0 else {e: float(rng.normal(0, 0.1)) for e in ERRORS}
        config = RunSpec().to_dict()
        config["predictor"]["errors"] = errors
        status = "ok" if i == 0 or rng.random() > 0.03 else rng.choice(["unstable", "failed"])
        metrics = None
        if status != "failed":
            metrics = {name: float(rng.random()) for name in metric_units()}
            metrics.update(bound_violations=0, clip_count=int(rng.integers(5)), completed=True)
            metrics.update(solver_failures=0)
        result = {
            "case_id": cid,
            "label": "nominal" if i == 0 else ", ".join(f"{k}={v:.4g}" for k, v in errors.items()),
            "variation": {f"predictor.errors.{k}": v for k, v in errors.items()},
            "config": config,
            "status": str(status),
            "reason": None if status == "ok" else f"{status}: synthetic",
            "metrics": metrics,
            "wall_time_s": float(rng.random()),
            "model_version": 1,
            "trajectory": f"{cid}.npz",
        }
        (out / "cases" / f"{cid}.json").write_text(json.dumps(result, indent=1))


def _best(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=10_000, help="cases (10000)")
    parser.add_argument("--repeat", type=int, default=3, help="best of R runs (3)")
    args = parser.parse_args()
    load = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "synthetic"
        t0 = time.perf_counter()
        synthetic_study(out, args.cases)
        size = sum(p.stat().st_size for p in (out / "cases").iterdir())
        print(
            f"{args.cases} synthetic case files, {size / 1e6:.1f} MB, written in "
            f"{time.perf_counter() - t0:.1f} s; 1-minute load {load:.2f}"
        )
        t_json = _best(lambda: load_results(out), args.repeat)
        t_write = _best(
            lambda: ((out / "results.parquet").unlink(missing_ok=True), write_tables(out)),
            args.repeat,
        )
        frame = load_results(out)
        t_parquet = _best(lambda: load_results(out), args.repeat)
        shipped = Path(tmp) / "shipped"
        shipped.mkdir()
        for name in ("study.json", "results.parquet"):
            shutil.copy2(out / name, shipped / name)
        t_shipped = _best(lambda: load_results(shipped), args.repeat)
        assert len(frame) == args.cases and load_results(shipped).equals(frame)
        parquet_kb = (out / "results.parquet").stat().st_size / 1e3
        print(
            f"table: {frame.shape[0]} rows x {frame.shape[1]} columns, "
            f"results.parquet {parquet_kb:.0f} kB"
        )
        print(f"load_results from the case files (JSON):    {t_json:6.3f} s")
        print(f"write_tables (JSON read + parquet + CSV):   {t_write:6.3f} s")
        print(f"load_results, results.parquet up to date:   {t_parquet:6.3f} s")
        print(f"load_results, shipped copy (parquet only):  {t_shipped:6.3f} s")
        verdict = "PASS" if t_parquet < TARGET_S else "FAIL"
        print(f"{verdict}: up-to-date load {t_parquet:.3f} s (target < {TARGET_S:.0f} s)")
        verdict = "PASS" if t_json < TARGET_S else "FAIL"
        print(
            f"{verdict}: first load from the JSON files {t_json:.3f} s (target < {TARGET_S:.0f} s)"
        )


if __name__ == "__main__":
    main()
