"""Closed loop on the paper's process: the 4-mode LinearPlant, 1-mode predictor, p = 70,
m = 5, Ts = 0.01 s (G5), set point 57 deg = 0.9948 rad on the encoder (G8), the controllers
as ``studies.controllers`` derives them from the rig.

The figures asserted here were measured and are in docs/controller.md; each assertion
keeps a margin of about 20 % (or a factor for the small residuals) so that it checks the
behaviour, not the last digit, and still fails if the controller stops working.
"""

from __future__ import annotations

import numpy as np
import pytest

from fem_plant.rig import RigSpec
from mpc import FullStateEstimator, KalmanEstimator, LinearMPC
from reduced_model import AssumedModesModel, LinearPlant
from studies.controllers import make_mpc, make_pi
from studies.linear_analysis import previous_defaults_mpc

TS = 0.01
THETA_REF = 0.9948  # rad, 57 deg (G8)


def _run(controller, plant: LinearPlant, T: float, v_m_bias: float = 0.0) -> dict:
    ref = np.array([plant.model.rig.hub.encoder_gain * THETA_REF, 0.0])
    plant.reset()
    controller.reset()
    n = round(T / TS)
    theta, tip, U = np.zeros(n), np.zeros(n), np.zeros((n, 2))
    y = np.zeros(2)
    for k in range(n):
        u = controller.step(y, ref)
        U[k] = u
        y = plant.step(u + np.array([v_m_bias, 0.0]), TS)
        theta[k] = plant.signals["theta"]
        tip[k] = plant.signals["tip_deflection"]
    t = TS * np.arange(1, n + 1)
    outside = np.nonzero(np.abs(theta - THETA_REF) > 0.02 * THETA_REF)[0]
    err = np.abs(theta - THETA_REF)
    return {
        "t": t,
        "theta": theta,
        "u": U,
        "rise": t[np.argmax(theta >= 0.9 * THETA_REF)] - t[np.argmax(theta >= 0.1 * THETA_REF)],
        "settle": t[min(outside[-1] + 1, n - 1)] if len(outside) else 0.0,
        "overshoot": (theta.max() - THETA_REF) / THETA_REF,
        "peak_tip": np.abs(tip).max(),
        "residual_tip": np.abs(tip[t >= 2.0]).max(),  # after both have reached the set point
        "error_3_5": err[(t >= 3.0) & (t <= 5.0)].max() if T >= 5.0 else np.nan,
        "final_error": err[t >= T - 1.0].max(),
    }


@pytest.fixture(scope="module")
def rig() -> RigSpec:
    return RigSpec.paper()


@pytest.fixture(scope="module")
def predictor(rig: RigSpec):
    return AssumedModesModel(rig, n_modes=1).discretize(TS)


@pytest.fixture(scope="module")
def scenario(rig: RigSpec, predictor) -> tuple[dict, dict]:
    plant = LinearPlant(AssumedModesModel(rig, n_modes=4))
    mpc = _run(make_mpc(rig, predictor), plant, 6.0)
    pi = _run(make_pi(rig, TS), plant, 6.0)
    return mpc, pi


def test_mpc_reaches_57_degrees(scenario) -> None:
    """Measured: rise 0.81 s, 2 % settling 1.23 s, overshoot 8e-8 %, error 1.7e-7 rad at
    5-6 s."""
    mpc, _ = scenario
    assert mpc["final_error"] < 1e-6
    assert mpc["settle"] < 1.4
    assert mpc["overshoot"] < 1e-4
    assert 0.6 < mpc["rise"] < 1.0
    assert np.all(np.abs(mpc["u"]) <= [50.0, 200.0])  # G8, hard


def test_paper_scenario_not_worse_than_the_previous_defaults(rig: RigSpec, scenario) -> None:
    """Issue 13, section 2: the default (``balanced``) tuning's settling, overshoot, peak
    tip and residual tip (t >= 2 s) on the paper scenario, each no worse than with the
    defaults before issue 13, run here (``previous_defaults_mpc``, built without
    studies.controllers). Measured 1.23 vs 1.23 s, 8e-8 vs 0.010 %, 64.7 vs 66.0 mm,
    0.143 vs 0.259 mm; the ``robust`` tuning overshoots 0.62 % and fails this."""
    mpc, _ = scenario
    plant = LinearPlant(AssumedModesModel(rig, n_modes=4))
    predictor = AssumedModesModel(rig, n_modes=1).discretize(TS)
    before = _run(previous_defaults_mpc(rig, predictor), plant, 6.0)
    for key in ("settle", "overshoot", "peak_tip", "residual_tip"):
        assert mpc[key] <= before[key], key
    robust = _run(make_mpc(rig, predictor, tuning="robust"), plant, 6.0)
    assert robust["overshoot"] > before["overshoot"]  # the trade the default avoids


def test_overshoot_comes_with_saturation(rig: RigSpec, predictor) -> None:
    """docs/controller.md, the ``robust`` tuning's overshoot: it is not the linear law's. On
    a move of 10 % of the 57 degrees no input reaches its bound and the hub overshoots by
    less than 1e-6 of the move (measured 2.7e-9); the full move's 0.62 % comes with its
    saturated piezo phase. Fails if the weights or the filter alone made the loop
    overshoot."""
    plant = LinearPlant(AssumedModesModel(rig, n_modes=4))
    mpc = make_mpc(rig, predictor, tuning="robust")
    target = 0.1 * THETA_REF
    ref = np.array([rig.hub.encoder_gain * target, 0.0])
    plant.reset()
    mpc.reset()
    y, theta, peak_u = np.zeros(2), [], np.zeros(2)
    for _ in range(600):
        u = mpc.step(y, ref)
        peak_u = np.maximum(peak_u, np.abs(u))
        y = plant.step(u, TS)
        theta.append(plant.signals["theta"])
    assert np.all(peak_u < [50.0, 200.0])  # unconstrained throughout
    assert abs(theta[-1] - target) < 1e-6 * target
    assert (max(theta) - target) / target < 1e-6


def test_pi_figures(scenario) -> None:
    """Symmetric optimum (45 deg): measured rise 0.56 s, overshoot 35 %, settling 3.1 s."""
    _, pi = scenario
    assert pi["rise"] == pytest.approx(0.56, rel=0.1)
    assert pi["overshoot"] == pytest.approx(0.35, rel=0.1)
    assert 2.5 < pi["settle"] < 3.7
    assert np.all(pi["u"][:, 1] == 0.0)


def test_mpc_vibration_below_pi(scenario) -> None:
    """Measured peak tip 63.9 mm (MPC) vs 123.2 mm (PI), ratio 0.52; residual (t >= 2 s)
    0.143 mm vs 11.4 mm, ratio 0.013."""
    mpc, pi = scenario
    assert mpc["peak_tip"] / pi["peak_tip"] < 0.6
    assert mpc["residual_tip"] / pi["residual_tip"] < 0.03


@pytest.mark.parametrize(
    ("record", "field", "factor"),
    [("beam", "youngs_modulus", f) for f in (0.7, 0.8, 0.9, 1.1, 1.2, 1.3)]
    + [("hub", "inertia", f) for f in (0.7, 0.85, 1.25, 1.5)],
)
@pytest.mark.parametrize("tuning", ["balanced", "robust"])
def test_robust_to_plant_mismatch(rig: RigSpec, predictor, record, field, factor, tuning) -> None:
    """Issue 13, section 2: the process's EI -30 .. +30 % or J_h -30 .. +50 % off the
    nominal predictor's; the hub-angle error over 3-5 s stays below 1e-4 rad. Measured at
    most 9.4e-5 at EI -30 % (``balanced``, the default) and 6.0e-5 at EI -10 % (``robust``);
    with the previous defaults 1.4e-2 at EI -30 %, a 1.5 Hz ring."""
    value = getattr(getattr(rig, record), field)
    plant = LinearPlant(AssumedModesModel(rig.replace(**{record: {field: value * factor}}), 4))
    res = _run(make_mpc(rig, predictor, tuning=tuning), plant, 5.0)
    assert res["error_3_5"] < 1e-4


def test_offset_free_with_amplifier_bias(rig: RigSpec, predictor) -> None:
    """A +2 V offset on v_m: the v_m input integrator removes it (measured error over the
    last second of 8 s: 9e-12 rad); the same controller with no integrator keeps an offset
    (measured 0.90 rad), so the test does depend on the disturbance model."""
    plant = LinearPlant(AssumedModesModel(rig, 4))
    res = _run(make_mpc(rig, predictor), plant, 8.0, v_m_bias=2.0)
    assert res["final_error"] < 1e-6
    none = KalmanEstimator(predictor, output_disturbances=(), input_disturbances=())
    res = _run(make_mpc(rig, predictor, estimator=none), plant, 8.0, v_m_bias=2.0)
    assert res["final_error"] > 1e-2


def test_ideal_full_state_feedback(rig: RigSpec) -> None:
    """Full-state feedback from the plant itself (model = plant, 1 mode): no estimator
    error, reaches the set point (error < 1e-6 rad after 6 s)."""
    model = AssumedModesModel(rig, n_modes=1)
    plant = LinearPlant(model)
    predictor = model.discretize(TS)
    mpc = make_mpc(rig, predictor, estimator=FullStateEstimator(predictor, lambda: plant.x))
    res = _run(mpc, plant, 6.0)
    assert res["final_error"] < 1e-6
    assert res["settle"] < 1.5


def test_generic_defaults_still_control(rig: RigSpec, predictor) -> None:
    """LinearMPC with only the amplifier limits (its own generic, rig-free defaults
    otherwise) still reaches the set point on the paper's process (measured: 2 % settling
    3.1 s, 18 % overshoot, error 9.1e-5 rad at 7-8 s): the generic defaults are sane, not
    tuned."""
    plant = LinearPlant(AssumedModesModel(rig, 4))
    mpc = LinearMPC(predictor, u_min=rig.amplifier.lower, u_max=rig.amplifier.upper)
    res = _run(mpc, plant, 8.0)
    assert res["final_error"] < 1e-3
