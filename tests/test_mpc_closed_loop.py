"""Closed loop on the paper's process: the 4-mode LinearPlant, 1-mode predictor, p = 70,
m = 5, Ts = 0.01 s (G5), set point 57 deg = 0.9948 rad = 0.3958 V on the encoder (G8).

The figures asserted here were measured and are in docs/controller.md; each assertion
keeps a margin of about 20 % (or a factor for the small residuals) so that it checks the
behaviour, not the last digit, and still fails if the controller stops working.
"""

from __future__ import annotations

import numpy as np
import pytest

from fem_plant.rig import RigSpec
from mpc import FullStateEstimator, LinearMPC, PIController
from reduced_model import AssumedModesModel, LinearPlant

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
    return {
        "t": t,
        "theta": theta,
        "u": U,
        "rise": t[np.argmax(theta >= 0.9 * THETA_REF)] - t[np.argmax(theta >= 0.1 * THETA_REF)],
        "settle": t[min(outside[-1] + 1, n - 1)] if len(outside) else 0.0,
        "overshoot": (theta.max() - THETA_REF) / THETA_REF,
        "peak_tip": np.abs(tip).max(),
        "residual_tip": np.abs(tip[t >= 2.0]).max(),  # after both have reached the set point
        "final_error": np.abs(theta[t >= T - 1.0] - THETA_REF).max(),
    }


@pytest.fixture(scope="module")
def rig() -> RigSpec:
    return RigSpec.paper()


@pytest.fixture(scope="module")
def scenario(rig: RigSpec) -> tuple[dict, dict]:
    predictor = AssumedModesModel(rig, n_modes=1).discretize(TS)
    plant = LinearPlant(AssumedModesModel(rig, n_modes=4))
    mpc = _run(LinearMPC(predictor, p=70, m=5), plant, 6.0)
    pi = _run(PIController.symmetric_optimum(rig, TS), plant, 6.0)
    return mpc, pi


def test_mpc_reaches_57_degrees(scenario) -> None:
    """Measured: rise 0.79 s, 2 % settling 1.23 s, overshoot 0.01 %, error < 3e-5 rad."""
    mpc, _ = scenario
    assert mpc["final_error"] < 1e-4
    assert mpc["settle"] < 1.5
    assert mpc["overshoot"] < 0.01
    assert 0.6 < mpc["rise"] < 1.0
    assert np.all(np.abs(mpc["u"]) <= [50.0, 200.0])  # G8, hard


def test_pi_figures(scenario) -> None:
    """Symmetric optimum (45 deg): measured rise 0.56 s, overshoot 35 %, settling 3.1 s."""
    _, pi = scenario
    assert pi["rise"] == pytest.approx(0.56, rel=0.1)
    assert pi["overshoot"] == pytest.approx(0.35, rel=0.1)
    assert 2.5 < pi["settle"] < 3.7
    assert np.all(pi["u"][:, 1] == 0.0)


def test_mpc_vibration_below_pi(scenario) -> None:
    """Measured peak tip 66.0 mm (MPC) vs 123.2 mm (PI), ratio 0.54; residual (t >= 2 s)
    0.27 mm vs 11.4 mm, ratio 0.024."""
    mpc, pi = scenario
    assert mpc["peak_tip"] / pi["peak_tip"] < 0.65
    assert mpc["residual_tip"] / pi["residual_tip"] < 0.1


def test_offset_free_with_20_percent_ei_error(rig: RigSpec) -> None:
    """Predictor EI 20 % low (E = 0.8 * 6.9e10): steady-state error < 1e-4 rad over the
    last second of 8 s (measured 2.3e-5 rad, the residual wobble of the modes 2 to 4)."""
    wrong = rig.replace(beam={"youngs_modulus": 0.8 * 6.9e10})
    predictor = AssumedModesModel(wrong, n_modes=1).discretize(TS)
    plant = LinearPlant(AssumedModesModel(rig, n_modes=4))
    res = _run(LinearMPC(predictor), plant, 8.0)
    assert res["final_error"] < 1e-4


def test_offset_free_with_amplifier_bias(rig: RigSpec) -> None:
    """A +2 V offset on v_m (a constant model error the hub integrator cannot absorb): the
    v_m input integrator of the default estimator removes it (measured 2e-5 rad); the
    same controller with MATLAB's output integrators only keeps an offset (measured
    3e-2 rad), so the test does depend on the disturbance model."""
    from mpc import KalmanEstimator

    predictor = AssumedModesModel(rig, n_modes=1).discretize(TS)
    plant = LinearPlant(AssumedModesModel(rig, n_modes=4))
    res = _run(LinearMPC(predictor), plant, 8.0, v_m_bias=2.0)
    assert res["final_error"] < 1e-4
    matlab = LinearMPC(predictor, estimator=KalmanEstimator(predictor, input_disturbances=()))
    res = _run(matlab, plant, 8.0, v_m_bias=2.0)
    assert res["final_error"] > 1e-2


def test_ideal_full_state_feedback(rig: RigSpec) -> None:
    """Full-state feedback from the plant itself (model = plant, 1 mode): no estimator
    error, reaches the set point (error < 1e-6 rad after 6 s)."""
    model = AssumedModesModel(rig, n_modes=1)
    plant = LinearPlant(model)
    predictor = model.discretize(TS)
    mpc = LinearMPC(predictor, estimator=FullStateEstimator(predictor, lambda: plant.x))
    res = _run(mpc, plant, 6.0)
    assert res["final_error"] < 1e-6
    assert res["settle"] < 1.5
