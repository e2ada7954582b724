"""The loop's linear analysis (issue 13, section 3) against independent references.

References: ``LinearMPC.step`` itself (the state-space law must reproduce it while no
bound is active), a scalar loop with closed-form margins and stability limit, the
separation principle (plant = predictor: closed-loop poles = state-feedback poles and
estimator poles), and the FEM EI/J_h study shipped in docs/studies/ei_jh_grid.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from fem_plant.rig import RigSpec
from mpc import MPCError
from mpc.analysis import (
    LinearController,
    close_loop,
    linear_controller,
    loop_analysis,
    stability_boundary,
)
from reduced_model import AssumedModesModel, LinearPlant
from studies.controllers import make_mpc
from studies.linear_analysis import (
    closed_loop_with_errors,
    plant_error_loops,
    predicted_boundary,
    previous_defaults_mpc,
    worst_case_decay,
)

TS = 0.01
STUDY = Path(__file__).resolve().parents[1] / "docs" / "studies" / "ei_jh_grid"


@pytest.fixture(scope="module")
def paper():
    rig = RigSpec.paper()
    return rig, AssumedModesModel(rig, 1).discretize(TS)


@pytest.mark.parametrize("bounds", ["none", "paper"])
def test_state_space_law_equals_step(paper, bounds) -> None:
    """A small move (2 % of the 57 deg set point, no bound active): 400 steps of
    LinearMPC.step on the 4-mode process and the state-space law fed the same
    measurements give the same u to 1e-9 V (measured 3e-11). No bound is active, so each
    step's box QP is solved by the exact unconstrained optimum (mpc.qp_solver), with the
    default solver settings: ProxSuite's iterations at eps_abs = 1e-13 had left 1.1e-9 V
    through a tuning's cond(H) = 2.6e4 (the default's: 1.7e4)."""
    rig, pred = paper
    kw = {} if bounds == "paper" else {"u_min": (-np.inf, -np.inf), "u_max": (np.inf, np.inf)}
    mpc = make_mpc(rig, pred, **kw)
    K = linear_controller(mpc)
    plant = LinearPlant(AssumedModesModel(rig, 4))
    r = np.array([rig.hub.encoder_gain * 0.02 * 0.9948, 0.0])
    plant.reset()
    mpc.reset()
    y = np.zeros(2)
    Y, U = [], []
    for _ in range(400):
        u = mpc.step(y, r)
        Y.append(y.copy())
        U.append(u)
        y = plant.step(u, TS)
    U = np.array(U)
    assert np.abs(U).max(axis=0)[0] < 50.0 and np.abs(U).max(axis=0)[1] < 200.0
    np.testing.assert_allclose(K.simulate(np.array(Y), r), U, rtol=0, atol=1e-9)


def test_scalar_loop_margins_and_boundary() -> None:
    """Integrator plant y(k+1) = y(k) + b u(k) under u = -K y: L(z) = K b / (z - 1).
    Closed forms: pole 1 - K b, gain margin 2 / (K b), phase margin 90 deg - w_c Ts / 2
    at w_c = 2 asin(K b / 2) / Ts, stable for K b < 2."""
    K, b, Ts = 0.5, 1.0, 0.01
    ctrl = LinearController(
        A=np.zeros((1, 1)),
        B=np.zeros((1, 2)),
        C=np.zeros((1, 1)),
        D=np.array([[-K, K]]),
        u0=np.zeros(1),
        b0=np.zeros(1),
        Ts=Ts,
        nu=1,
        ny=1,
    )

    def plant(gain: float) -> SimpleNamespace:
        return SimpleNamespace(A=[[1.0]], B=[[gain]], C=[[1.0]], D=[[0.0]], Ts=Ts)

    cl = close_loop(ctrl, plant(b))
    np.testing.assert_allclose(np.sort(np.abs(cl.poles)), [0.0, 1 - K * b], atol=1e-12)
    a = loop_analysis(ctrl, plant(b), n_frequencies=20000)
    m = a.margins[0]
    wc = 2 * math.asin(K * b / 2) / Ts
    assert m.gain_margin_db == pytest.approx(20 * math.log10(2 / (K * b)), abs=1e-6)
    assert m.gain_margin_frequency == pytest.approx(math.pi / Ts, rel=1e-4)
    assert m.phase_margin_deg == pytest.approx(90 - math.degrees(wc * Ts / 2), abs=1e-3)
    assert m.phase_margin_frequency == pytest.approx(wc, rel=1e-4)
    # sensitivity 1 / (1 + L) peaks at z = -1: 1 / (1 - K b / 2)
    assert a.input_sensitivity_peak == pytest.approx(1 / (1 - K * b / 2), rel=1e-6)
    crossing = stability_boundary(lambda g: close_loop(ctrl, plant(g)), [0.5, 3.0, 6.0], tol=1e-9)
    assert len(crossing) == 1
    value, _, stable_above = crossing[0]
    assert value == pytest.approx(2 / K, abs=1e-8) and not stable_above
    with pytest.raises(MPCError, match=r"^values:"):
        stability_boundary(lambda g: close_loop(ctrl, plant(g)), [1.0])


def test_separation_principle(paper) -> None:
    """Plant = the predictor's own model: the closed-loop poles are the state-feedback
    poles (A + B K on [x; u(k-1)]) and the estimator's (A - A M C), to 1e-8."""
    rig, pred = paper
    mpc = make_mpc(rig, pred, u_min=(-np.inf,) * 2, u_max=(np.inf,) * 2)
    K = linear_controller(mpc)
    est = mpc.estimator
    na = est.A.shape[0]
    Kx, Ku = K.C[:, :na] @ np.linalg.inv(np.eye(na) - est.gain @ est.C), K.C[:, na:]
    sf = np.block([[est.A + est.B @ Kx, est.B @ Ku], [Kx, Ku]])
    expected = np.concatenate(
        [np.linalg.eigvals(sf), np.linalg.eigvals(est.A - est.A @ est.gain @ est.C)]
    )
    # the plant has no disturbance states: drop the estimator's integrator pole once
    got = close_loop(K, pred).poles
    for p in got:
        assert np.min(np.abs(expected - p)) < 1e-8


def test_linear_controller_needs_a_gain(paper) -> None:
    from mpc import FullStateEstimator

    rig, pred = paper
    mpc = make_mpc(rig, pred, estimator=FullStateEstimator(pred, lambda: np.zeros(4)))
    with pytest.raises(MPCError, match=r"^mpc:"):
        linear_controller(mpc)


def test_boundary_of_the_previous_defaults() -> None:
    """The linear loop of the previous defaults around the 8-mode truth (stiffness damping
    like the FEM, G7): at J_h error 0 it goes unstable at an EI error of +69.5 % (measured;
    docs/controller.md); with those defaults the FEM study had its limit cycles at +150 %
    and +300 %."""
    b = predicted_boundary(
        RigSpec.paper(), "bending_stiffness", [0.4, 0.8, 1.5], controller=previous_defaults_mpc
    )
    assert len(b) == 1 and 0.6 < b[0][0] < 0.8 and not b[0][2]


def _study_design(rig, model):
    """The design the shipped study was run with (model version 3): the defaults, each
    setting derived from the predictor's rig (studies.mpc_design: p by G5's rule, the motor
    move weight and filter noise on the rig's scale)."""
    return make_mpc(rig, model)


def test_boundary_matches_the_fem_study() -> None:
    """The shipped EI/J_h study (docs/studies/ei_jh_grid, 45 FEM cases, run with the current
    defaults) against the linear loop of the same controller around the 8-mode truth: the
    7 cases the FEM run marks unstable (the J_h +100 % row from EI -20 % up: actuator limit
    cycles) are exactly the linearly unstable ones (spectral radius > 1), and every ok case
    is linearly stable. Under the fixed design of model version 2 (p = 70, weights
    unscaled) the same agreement held for its 6 (the row from EI 0 %). A wrong law, plant or
    criterion would break the case-for-case agreement. (With the robust tuning the same
    agreement held for its 9 unstable cases.)"""
    truth = RigSpec.paper()
    with (STUDY / "cases.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 45
    assert sum(row["status"] == "unstable" for row in rows) == 7
    for row in rows:
        errors = {
            name: float(row[f"predictor.errors.{name}"])
            for name in ("bending_stiffness", "hub_inertia")
        }
        cl = closed_loop_with_errors(truth, errors, controller=_study_design)
        assert (cl.spectral_radius > 1.0) == (row["status"] == "unstable"), (errors, row["status"])


def test_design_criterion_of_the_tunings() -> None:
    """The robust-decay criterion of docs/controller.md over the issue's uncertainty set
    (4-mode process, EI -30 .. +30 %, J_h -30 .. +50 %): the ``robust`` tuning keeps every
    pole below 30 rad/s decaying at >= 3.9 1/s (measured 3.94) and the higher modes at
    >= 1.4 1/s (1.49); the ``balanced`` default, chosen by the paper scenario's numbers, the
    time-domain table and a nominal decay of 2.5 1/s instead, at 2.45 and 1.03 1/s
    (asserted > 2.2 and > 0.9: a tuning whose loop decays slower is not the documented
    one); the previous defaults had 0.021 1/s (EI -30 %: the 1.5 Hz ring)."""
    rig = RigSpec.paper()

    def tuned(name: str):
        return lambda r, model: make_mpc(r, model, tuning=name)

    low, high = worst_case_decay(plant_error_loops(rig, controller=tuned("robust")))
    assert low > 3.9 and high > 1.4
    low, high = worst_case_decay(plant_error_loops(rig))
    assert 2.2 < low < 3.5 and high > 0.9
    low, _ = worst_case_decay(plant_error_loops(rig, controller=previous_defaults_mpc))
    assert low < 0.05
