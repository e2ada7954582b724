"""studies.controllers: the one place where controller settings come from a rig (issue 12).

References: the rig's own fields (amplifier limits, encoder gain) and the predictor's step
response computed here by stepping the model; and the source of mpc/, which must not know
the rig.
"""

from __future__ import annotations

import ast
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from fem_plant.rig import RigSpec
from mpc import KalmanEstimator
from reduced_model import AssumedModesModel
from studies.controllers import DEFAULT_TUNING, TUNINGS, make_mpc

MPC_DIR = Path(__file__).resolve().parents[1] / "mpc"


def _peak_v_oc(model, u_m: float) -> float:
    x = np.zeros(model.A.shape[0])
    peak = 0.0
    for _ in range(200):
        x = model.A @ x + model.B @ np.array([u_m, 0.0])
        peak = max(peak, abs(model.C[1] @ x))
    return peak


@pytest.mark.parametrize(
    "change",
    [
        {},
        {"amplifier": {"motor_voltage_max": 24.0, "motor_voltage_min": -12.0}},
        {"hub": {"encoder_gain": 1.0}, "tip_mass": 0.05},
    ],
    ids=["paper", "amplifier", "encoder and payload"],
)
def test_mpc_settings_follow_the_rig(change) -> None:
    rig = RigSpec.paper().replace(**change)
    model = AssumedModesModel(rig, 1).discretize(0.01)
    mpc = make_mpc(rig, model)
    pb = mpc.problem
    amp = rig.amplifier
    np.testing.assert_array_equal(pb.u_min, amp.lower)
    np.testing.assert_array_equal(pb.u_max, amp.upper)
    np.testing.assert_array_equal(pb.input_scale, amp.upper - amp.lower)
    v_oc = TUNINGS[DEFAULT_TUNING].v_oc_scale_fraction * _peak_v_oc(model, amp.motor_voltage_max)
    np.testing.assert_allclose(pb.output_scale, [rig.hub.encoder_gain, v_oc], rtol=1e-12)
    # G5's rule (studies.mpc_design.design_horizon): p - m whole blocks of m = 5 samples
    # spanning the rigid hub's 95 % settling 3 J / B (closed form; 0.631 s on the paper's
    # rig: p = 70; the payload's 0.789 s: p = 85), shorter here than the move's.
    lag = 3.0 * rig.rigid_inertia / rig.first_order_hub.friction
    assert (pb.p, pb.m) == (5 + 5 * math.ceil(lag / 0.05), 5)
    assert mpc.design.horizon_rule == "hub lag 3 J / B"
    est = mpc.estimator
    assert isinstance(est, KalmanEstimator)
    assert est.output_disturbances == () and est.input_disturbances == (0,)


def test_options_override_and_errors() -> None:
    rig = RigSpec.paper()
    model = AssumedModesModel(rig, 1).discretize(0.01)
    mpc = make_mpc(rig, model, p=20, m=3, u_max=(10.0, 10.0), move_weights=(1.0, 1.0))
    assert (mpc.problem.p, mpc.problem.m) == (20, 3)
    np.testing.assert_array_equal(mpc.problem.u_max, [10.0, 10.0])
    np.testing.assert_array_equal(mpc.problem.move_weights, [1.0, 1.0])
    est = KalmanEstimator(model)
    assert make_mpc(rig, model, estimator=est).estimator is est
    with pytest.raises(TypeError, match=r"^rig:"):
        make_mpc(rig.to_dict(), model)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"^tuning: .*'fast'"):
        make_mpc(rig, model, tuning="fast")
    # a tuning given as an MPCTuning is used as it is; an explicit option still wins
    custom = replace(TUNINGS["robust"], terminal_weight=0.5)
    mpc = make_mpc(rig, model, tuning=custom)
    assert mpc.problem.terminal_weight == 0.5
    np.testing.assert_array_equal(mpc.problem.move_weights, custom.move_weights)
    assert make_mpc(rig, model, terminal_weight=0.0).problem.terminal_weight == 0.0


def test_mpc_package_knows_no_rig() -> None:
    """No module of mpc/ imports the rig description, and mpc/defaults.py holds no number
    of the paper's rig (checked on the parsed source: the paper's J_h, B_m, k_u, k_theta,
    amplifier limits, set point and the old scale factors)."""
    rig_numbers = {0.14, 0.95, 0.06, 0.3979, 50.0, 200.0, 0.3958, 0.9948, 0.03, 100.0, 400.0}
    for path in MPC_DIR.glob("*.py"):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module:
                assert not node.module.startswith(("fem_plant.rig", "studies")), path.name
            if isinstance(node, ast.Import):
                assert all(not a.name.startswith("studies") for a in node.names), path.name
            if isinstance(node, ast.Name):
                assert node.id != "RigSpec", path.name
        if path.name == "defaults.py":
            consts = {
                n.value
                for n in ast.walk(tree)
                if isinstance(n, ast.Constant) and isinstance(n.value, float)
            }
            assert not consts & rig_numbers, consts & rig_numbers
