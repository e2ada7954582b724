"""Benchmark of the loop's imperfections (studies.loop): their cost in the closed loop.

Run ``python benchmarks/bench_loop.py``. It prints its figures and PASS/FAIL against the
targets; it is not a test. The imperfections "on" here: a computational delay of
0.37 Ts (it splits one plant step per sample), noise, 16-bit quantizers on both channels
and the sensor electronics with R = 1 Mohm (tau = 2.7 s with Table IV's C_c).

1. The harness's own cost per sample, on the 4-mode linear process with an open-loop
   input (the cheapest plant, so the overhead is visible), each imperfection alone and
   all together. Target: the measurement chain (sensor electronics and quantizers) costs
   at most 12.5 us more per sample, 1 % of the FEM's budget at 8x real time (1.25 ms per
   10 ms sample). The delay's cost is the plant's: one more plant step per sample.
2. The FEM truth at 16 elements, 5 s of the paper's 57 degree MPC move (the input changes
   every sample, as it does in every study): wall time and real-time factor, ideal vs on.
   Target with the loop's imperfections on: at least 8x faster than real time (issue 14).
"""

from __future__ import annotations

import argparse
import math
import os
import time

import numpy as np

from fem_plant import FemPlant, RigSpec
from reduced_model import AssumedModesModel, LinearPlant
from studies.controllers import make_mpc
from studies.harness import OpenLoop, simulate
from studies.loop import LoopOptions, Quantizer

TS = 0.01  # s (G5)
DURATION = 5.0  # s
SET_POINT = math.radians(57.0)  # rad (G8)
OVERHEAD_TARGET_US = 12.5
RTF_TARGET = 8.0


def loop_on(rig: RigSpec) -> tuple[LoopOptions, RigSpec]:
    """The imperfections this benchmark turns on, and the rig with the sensor electronics."""
    opts = LoopOptions(
        delay=0.37 * TS,
        noise_std=(1e-4, 1e-5),
        quantizers={
            "v_theta": Quantizer.from_bits(16, -10.0, 10.0),
            "v_oc": Quantizer.from_bits(16, -0.1, 0.1),
        },
    )
    return opts, rig.replace(sensor={"input_resistance": 1e6})


def _interleaved(runs: dict, repeats: int) -> tuple[dict[str, float], dict]:
    """Best wall time (s) of each run, the runs interleaved so load drifts hit all alike."""
    best = dict.fromkeys(runs, np.inf)
    last = {}
    for _ in range(repeats):
        for label, run in runs.items():
            t0 = time.perf_counter()
            last[label] = run()
            best[label] = min(best[label], time.perf_counter() - t0)
    return best, last


def overhead(repeats: int) -> bool:
    rig = RigSpec.paper()
    opts, rig_on = loop_on(rig)
    adc = LoopOptions(quantizers=opts.quantizers)
    n = round(DURATION / TS)
    u = np.array([10.0, 50.0])

    def run(rig: RigSpec, loop: LoopOptions | None):
        plant = LinearPlant(AssumedModesModel(rig, 4))
        return lambda: simulate(plant, OpenLoop(lambda t: u, TS), [0, 0], DURATION, TS, loop=loop)

    walls, _ = _interleaved(
        {
            "ideal loop": run(rig, None),
            "R + 16-bit ADCs": run(rig_on, adc),
            "noise": run(rig, LoopOptions(noise_std=opts.noise_std)),
            "delay 0.37 Ts": run(rig, LoopOptions(delay=opts.delay)),
            "imperfections on": run(rig_on, opts),
        },
        repeats,
    )
    print(f"1. harness, 4-mode linear process, {DURATION:g} s ({n} samples), best of {repeats}")
    base = walls["ideal loop"]
    for label, wall in walls.items():
        extra = (wall - base) / n * 1e6
        print(
            f"   {label:18s}  {wall * 1e3:8.2f} ms  {wall / n * 1e6:7.2f} us/sample  "
            f"({extra:+7.2f} us)"
        )
    print(
        "   (noise: one seeded normal draw per sample, as before issue 14; delay: a second "
        "plant step per sample)"
    )
    extra = (walls["R + 16-bit ADCs"] - base) / n * 1e6
    ok = extra <= OVERHEAD_TARGET_US
    verdict = "PASS" if ok else "FAIL"
    print(
        f"   sensor electronics + quantizers: {extra:+.2f} us per sample, target <= "
        f"{OVERHEAD_TARGET_US} us: {verdict}"
    )
    return ok


def fem_real_time(repeats: int) -> bool:
    rig = RigSpec.paper()
    opts, rig_on = loop_on(rig)
    reference = [rig.hub.encoder_gain * SET_POINT, 0.0]
    adc = opts.replace(delay=0.0)
    configs = {
        "ideal loop": (rig, None),
        "delay 0.37 Ts": (rig, LoopOptions(delay=opts.delay)),
        "R = 1 Mohm": (rig_on, None),
        "noise + 16-bit ADC": (rig, adc),
        "imperfections on": (rig_on, opts),
    }
    plants = {}

    def make(truth: RigSpec, loop: LoopOptions | None, label: str):
        model = AssumedModesModel(rig, 1)  # the paper's 1-mode predictor, nominal rig
        mpc = make_mpc(rig, model.discretize(TS), p=70, m=5)
        plant = plants[label] = FemPlant(truth)
        return lambda: simulate(plant, mpc, reference, DURATION, TS, loop=loop)

    runs = {label: make(truth, loop, label) for label, (truth, loop) in configs.items()}
    walls, trajs = _interleaved(runs, repeats)
    print(
        f"2. FEM truth (16 elements) + MPC, {DURATION:g} s of the 57 degree move, best of {repeats}"
    )
    for label, wall in walls.items():
        if not trajs[label].completed:
            raise RuntimeError(trajs[label].error)
        stats = plants[label].solver_statistics()
        print(
            f"   {label:18s}  {wall:6.2f} s wall  {DURATION / wall:6.1f}x faster than real "
            f"time; {stats['steps']} steps, {stats['newton_iterations']} Newton iterations, "
            f"{stats['jacobians']} Jacobians"
        )
    ok = DURATION / walls["imperfections on"] >= RTF_TARGET
    print(f"   target with the imperfections on >= {RTF_TARGET:g}x: {'PASS' if ok else 'FAIL'}")
    return ok


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeats", type=int, default=3, help="timing repeats (best taken)")
    args = parser.parse_args()
    print(f"load average {os.getloadavg()[0]:.2f} (1 min)")
    ok = overhead(args.repeats) & fem_real_time(args.repeats)
    print("PASS" if ok else "FAIL")


if __name__ == "__main__":
    main()
