"""The QP solver behind LinearMPC: its exact reductions against the full QP, and KKT.

References: the KKT conditions checked independently of any solver
(``mpc_reference.kkt_violation``: active set from the solution, multipliers by
non-negative least squares), the brute-force optimum of small problems
(``mpc_reference.brute_force_plan``), and ProxSuite on the full QP
(``ProxQPSolver(working_set=False)``).
"""

from __future__ import annotations

import numpy as np
import pytest
from mpc_reference import kkt_violation, random_model

from fem_plant.rig import RigSpec
from mpc import FullStateEstimator, LinearMPC, ProxQPSolver
from reduced_model import AssumedModesModel, LinearPlant
from studies.controllers import make_mpc

TS = 0.01


def _closed_loop(mpc, steps: int, plant, ref):
    plant.reset()
    mpc.reset()
    y = np.zeros(2)
    out = []
    for _ in range(steps):
        u = mpc.step(y, ref)
        rec = mpc.last
        g, lo, hi = mpc.last_qp()
        out.append((u, rec, g, lo, hi, mpc.last_solution))
        y = plant.step(u, TS)
    return out


@pytest.fixture(scope="module")
def paper():
    rig = RigSpec.paper()
    pred = AssumedModesModel(rig, 1).discretize(TS)
    ref = np.array([rig.hub.encoder_gain * 0.9948, 0.0])  # 57 deg (G8)
    return rig, pred, ref


@pytest.mark.parametrize(
    "kw",
    [
        {"du_min": (-5.0, -50.0), "du_max": (5.0, 50.0)},
        {"y_max": "set point"},
        {"y_max": "set point", "du_min": (-5.0, -50.0), "du_max": (5.0, 50.0)},
    ],
    ids=["rate", "soft", "soft+rate"],
)
def test_paper_move_with_rows_is_optimal(paper, kw) -> None:
    """The 57 degree move with rate bounds and/or the soft bound v_theta <= set point
    (active along the horizon near the end of the move, the benchmark's hard case): every
    step is solved, every solution is a KKT point of its full QP (independent check,
    violations below 1e-6 in scaled units: ProxSuite's eps_abs = 1e-9 on its own
    residuals), the working set is what solves them, and it takes few iterations (measured
    max 25 with the soft bound; 449 before the reductions, issue 13)."""
    rig, pred, ref = paper
    kw = {k: ((ref[0], np.inf) if v == "set point" else v) for k, v in kw.items()}
    mpc = make_mpc(rig, pred, **kw)
    plant = LinearPlant(AssumedModesModel(rig, 4))
    q = mpc.qp_data
    methods = set()
    for k, (_, rec, g, lo, hi, z) in enumerate(_closed_loop(mpc, 300, plant, ref)):
        assert rec.solved, (k, rec.status)
        assert rec.iterations <= 100, (k, rec.iterations)
        methods.add(rec.qp_method)
        primal, dual = kkt_violation(q.H, g, q.l_box, q.u_box, q.G_in, lo, hi, z, tol=1e-7)
        assert primal < 1e-6 and dual < 1e-6, (k, rec.qp_method, primal, dual)
    assert methods <= {"relaxed", "active set", "working set", "full"}
    assert "active set" in methods


def test_first_rate_bounded_step_takes_all_rows_at_once(paper) -> None:
    """From rest with rate bounds alone (10 rows, as many as the working set holds) the
    first step, which has no previous active set, solves the hard QP with every row in one
    ProxSuite call: 26 iterations in all with the relaxed QP's (measured; the rounds of the
    most violated rows took 42 over three calls, up to 1.3 ms), and a KKT point of the full
    QP (independent check)."""
    rig, pred, ref = paper
    mpc = make_mpc(rig, pred, du_min=(-5.0, -50.0), du_max=(5.0, 50.0))
    plant = LinearPlant(AssumedModesModel(rig, 4))
    (_, rec, g, lo, hi, z), *_ = _closed_loop(mpc, 1, plant, ref)
    assert rec.qp_method == "working set" and rec.iterations <= 30, rec.iterations
    q = mpc.qp_data
    primal, dual = kkt_violation(q.H, g, q.l_box, q.u_box, q.G_in, lo, hi, z, tol=1e-7)
    assert primal < 1e-6 and dual < 1e-6


def test_single_row_fast_path_is_the_general_path(paper, monkeypatch) -> None:
    """The common active-set step (one soft row active, no input at a bound) takes a path
    with fewer numpy calls (``_polish_single``, for speed: issue 13's ProxSuite-to-quadprog
    ratio). It must be the general KKT solve's result to the bit: the same 57 degree move
    with the soft bound, with the fast path and with it disabled, gives identical inputs,
    plans and methods at every step, and the fast path is taken (most steps)."""
    import mpc.qp_solver as qs

    rig, pred, ref = paper
    plant = LinearPlant(AssumedModesModel(rig, 4))
    calls = {"taken": 0}
    fast = qs._ProxQPMPC._polish_single

    def counting(self, *args):
        out = fast(self, *args)
        calls["taken"] += out is True
        return out

    monkeypatch.setattr(qs._ProxQPMPC, "_polish_single", counting)
    with_fast = _closed_loop(make_mpc(rig, pred, y_max=(ref[0], np.inf)), 300, plant, ref)
    monkeypatch.setattr(qs._ProxQPMPC, "_polish_single", lambda self, *args: None)
    general = _closed_loop(make_mpc(rig, pred, y_max=(ref[0], np.inf)), 300, plant, ref)
    assert calls["taken"] > 200
    for (ua, ra, *_, za), (ub, rb, *_, zb) in zip(with_fast, general, strict=True):
        np.testing.assert_array_equal(ua, ub)
        np.testing.assert_array_equal(za, zb)
        assert ra.qp_method == rb.qp_method


def test_working_set_equals_full_qp(paper) -> None:
    """Same steps with and without the reductions: first moves agree to 1e-6 of the input
    range (the issue's tolerance; both are ProxSuite solutions at eps_abs = 1e-9)."""
    rig, pred, ref = paper
    plant = LinearPlant(AssumedModesModel(rig, 4))
    kw = {"y_max": (ref[0], np.inf), "du_min": (-5.0, -50.0), "du_max": (5.0, 50.0)}
    a = make_mpc(rig, pred, **kw)
    b = make_mpc(rig, pred, solver=ProxQPSolver(working_set=False), **kw)
    span = a.problem.u_max - a.problem.u_min
    plant.reset()
    a.reset()
    b.reset()
    y = np.zeros(2)
    for _ in range(250):
        ua = a.step(y, ref)
        ub = b.step(y, ref)
        assert b.last.qp_method == "full"
        np.testing.assert_allclose(ua / span, ub / span, atol=1e-6)
        y = plant.step(ua, TS)


def test_infeasible_output_bound_uses_the_slack() -> None:
    """A soft bound the inputs cannot meet (|v| <= 0.1 on an output pushed to 3 by the
    reference, inputs in [-0.1, 0.1]): the hard sub-problem cannot be solved or needs
    multipliers above soft_weight / 2, so the full QP with the slack decides, and its
    solution is a KKT point of the full QP with a positive slack."""
    rng = np.random.default_rng(3)
    model = random_model(rng, n=3)
    x0 = np.array([2.0, -1.0, 0.5])
    mpc = LinearMPC(
        model,
        p=10,
        m=3,
        u_min=(-0.1, -0.1),
        u_max=(0.1, 0.1),
        y_min=(-0.1, -np.inf),
        y_max=(0.1, np.inf),
        estimator=FullStateEstimator(model, lambda: x0),
        soft_weight=50.0,
    )
    mpc.step(model.C @ x0, np.array([3.0, 0.0]))
    rec = mpc.last
    assert rec.solved and rec.qp_method == "full"
    z = mpc.last_solution
    assert z[-1] > 1e-3  # the slack is in use
    q = mpc.qp_data
    g, lo, hi = mpc.last_qp()
    primal, dual = kkt_violation(q.H, g, q.l_box, q.u_box, q.G_in, lo, hi, z, tol=1e-7)
    assert primal < 1e-7 and dual < 1e-6
