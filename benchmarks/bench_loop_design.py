"""Step time of the loop-aware MPC design (issue 21 item 2; docs/controller.md).

Closed loop on the 4-mode LinearPlant, the paper's 57 degree move, 600 steps (the loop of
``bench_mpc.py``): the median ``LinearMPC.step`` time, best of 3 passes, of

* the ideal-loop design (``make_mpc(rig, model)``);
* the loop-aware design with 5 added states (sensor high-pass R = 1 Mohm, motor and piezo
  lags 1 ms and 10 us, a 4 ms delay, 16-bit converters) and no slew rate: box-only QPs;
* the same with the typical slew rates (1e4 and 5e5 V/s) as move bounds: rate rows.

Run::

    python benchmarks/bench_loop_design.py
"""

from __future__ import annotations

import os
import sys

from studies._blas import limit_blas_threads

_BLAS_SET_HERE = limit_blas_threads()  # one BLAS thread, before numpy is imported

sys.path.insert(0, os.path.dirname(__file__))

import numpy as np  # noqa: E402
from bench_mpc import STEPS, TS, closed_loop  # noqa: E402

from fem_plant.rig import RigSpec  # noqa: E402
from reduced_model import AssumedModesModel, LinearPlant  # noqa: E402
from studies.controllers import make_mpc  # noqa: E402
from studies.loop import LoopOptions, Quantizer  # noqa: E402
from studies.loop_design import LoopDesign  # noqa: E402


def main() -> None:
    rig = RigSpec.paper()
    q16 = {"v_theta": Quantizer.from_bits(16, -10, 10), "v_oc": Quantizer.from_bits(16, -0.1, 0.1)}
    lags = rig.replace(
        amplifier={"motor_time_constant": 1e-3, "piezo_time_constant": 1e-5},
        sensor={"input_resistance": 1e6},
    )
    slew = lags.replace(amplifier={"motor_slew_rate": 1e4, "piezo_slew_rate": 5e5})
    loop = LoopOptions(delay=0.004, quantizers=q16)
    designs = {
        "ideal-loop design": make_mpc(rig, AssumedModesModel(rig, 1).discretize(TS)),
        "loop-aware, 5 states, box only": make_mpc(
            lags, AssumedModesModel(lags, 1).discretize(TS),
            loop=LoopDesign(loop, AssumedModesModel(lags, 1)),
        ),
        "loop-aware, with slew-rate move bounds": make_mpc(
            slew, AssumedModesModel(slew, 1).discretize(TS),
            loop=LoopDesign(loop, AssumedModesModel(slew, 1)),
        ),
    }
    print(f"load average {os.getloadavg()[0]:.2f}")
    base = None
    for name, ctrl in designs.items():
        medians = []
        for _ in range(3):
            out = closed_loop(ctrl, LinearPlant(AssumedModesModel(rig, n_modes=4)), STEPS)
            medians.append(float(np.median(out["step_us"])))
        best = min(medians)
        base = best if base is None else base
        methods = dict(zip(*np.unique(out["method"].astype(str), return_counts=True), strict=True))
        print(f"{name}: median step {best:.1f} us ({best / base:.2f}x), QP methods {methods}")


if __name__ == "__main__":
    main()
