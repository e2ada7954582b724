"""simulate() refuses a controller designed for another sample time (issue 12)."""

from __future__ import annotations

import numpy as np
import pytest

from mpc import LinearMPC
from reduced_model import AssumedModesModel, LinearPlant
from studies.controllers import make_pi
from studies.harness import OpenLoop, simulate


def test_controller_sample_time_must_match(paper_rig):
    # The case: an MPC designed at Ts = 0.01 s run at 0.05 s used to run silently
    # (peak tip 963 mm, never settles). Now an InputError naming Ts and both values,
    # before the plant is touched.
    plant = LinearPlant(AssumedModesModel(paper_rig, 2))
    mpc = LinearMPC(AssumedModesModel(paper_rig, 1).discretize(0.01), p=20, m=3)
    plant.step([10.0, 0.0], 0.01)
    with pytest.raises(
        ValueError, match=r"^Ts: must equal the controller's own sample time 0\.01 s.*got 0\.05"
    ):
        simulate(plant, mpc, [0.1, 0.0], duration=1.0, Ts=0.05)
    assert plant.time == pytest.approx(0.01)  # nothing ran, not even the reset
    pi = make_pi(paper_rig, 0.02)
    with pytest.raises(ValueError, match=r"0\.02 s"):
        simulate(plant, pi, [0.1, 0.0], duration=1.0, Ts=0.01)
    # Equal sample times run; a controller without Ts (OpenLoop) is not checked.
    assert simulate(plant, mpc, [0.1, 0.0], duration=0.1, Ts=0.01).error is None
    run = simulate(plant, OpenLoop(lambda t: np.zeros(2), 0.05), [0.0, 0.0], 0.1, 0.01)
    assert run.error is None
