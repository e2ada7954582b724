"""Benchmark of the ProxSuite MPC on the paper's problem (issue 4).

Closed loop: the 4-mode LinearPlant, the default ``LinearMPC`` on the 1-mode predictor
(p = 70, m = 5, Ts = 0.01 s), the 57 degree move (G8). Prints

* per-step time of ``LinearMPC.step`` (checks, estimator, QP update, solve): median, p99;
* the first-move error against an exact active-set solution (quadprog) of every QP;
* the same QPs solved by quadprog, by OSQP (warm started, updated in place) and by a
  straightforward CVXPY formulation rebuilt each step, and ProxSuite with other
  initial guesses and tolerances;
* the targets of issue 4 and whether they are met.

Optional dependencies: quadprog, osqp, cvxpy (the ``bench`` extra). Run::

    python benchmarks/bench_mpc.py [--runs 3] [--cvxpy-steps 100]
"""

from __future__ import annotations

import argparse
import gc
import time

import numpy as np
import scipy.sparse as sp
from proxsuite import proxqp

from fem_plant.rig import RigSpec
from mpc import LinearMPC
from reduced_model import AssumedModesModel, LinearPlant

TS = 0.01
THETA_REF = 0.9948  # rad, 57 deg (G8)


def closed_loop(ctrl: LinearMPC, plant: LinearPlant, steps: int) -> dict[str, np.ndarray]:
    """Run the 57 degree move; return per-step times, iterations, QP data and first moves."""
    ref = np.array([plant.model.rig.hub.encoder_gain * THETA_REF, 0.0])
    plant.reset()
    ctrl.reset()
    y = np.zeros(2)
    nz = ctrl.qp_data.nz
    out = {
        "step_us": np.zeros(steps),
        "solve_us": np.zeros(steps),
        "iter": np.zeros(steps, dtype=int),
        "g": np.zeros((steps, nz)),
        "l": np.zeros((steps, ctrl.qp_data.n_in)),
        "u": np.zeros((steps, ctrl.qp_data.n_in)),
        "z": np.zeros((steps, nz)),
        "solved": np.zeros(steps, dtype=bool),
        "relaxed": np.zeros(steps, dtype=bool),
    }
    gc.disable()
    try:
        for k in range(steps):
            u = ctrl.step(y, ref)
            y = plant.step(u, TS)
            rec = ctrl.last
            out["step_us"][k] = rec.step_time_us
            out["solve_us"][k] = rec.solve_time_us
            out["iter"][k] = rec.iterations
            out["solved"][k] = rec.solved
            out["relaxed"][k] = rec.relaxed
            out["g"][k], out["l"][k], out["u"][k] = ctrl.last_qp()
            out["z"][k] = ctrl._z  # the scaled plan (benchmark-only peek)
    finally:
        gc.enable()
    return out


def quadprog_data(ctrl: LinearMPC) -> tuple[np.ndarray, np.ndarray, list, list]:
    """quadprog's ``C^T x >= b`` form of the QP: rows and the per-step bound selectors."""
    q = ctrl.qp_data
    nz = q.nz
    cols, const_b = [], []
    for i in range(nz):
        if np.isfinite(q.l_box[i]):
            cols.append(np.eye(nz)[i])
            const_b.append(q.l_box[i])
        if np.isfinite(q.u_box[i]):
            cols.append(-np.eye(nz)[i])
            const_b.append(-q.u_box[i])
    lo_rows = [i for i in range(q.n_in) if np.isfinite(q.in_lo0[i])]
    hi_rows = [i for i in range(q.n_in) if np.isfinite(q.in_hi0[i])]
    for i in lo_rows:
        cols.append(q.G_in[i])
    for i in hi_rows:
        cols.append(-q.G_in[i])
    C = np.array(cols).T.copy()
    return C, np.array(const_b), lo_rows, hi_rows


def bench_quadprog(ctrl: LinearMPC, data: dict) -> tuple[np.ndarray, np.ndarray]:
    import quadprog

    C, b0, lo_rows, hi_rows = quadprog_data(ctrl)
    H = np.array(ctrl.qp_data.H)
    n = len(data["g"])
    sols = np.zeros_like(data["z"])
    times = np.zeros(n)
    for k in range(n):
        b = np.concatenate([b0, data["l"][k][lo_rows], -data["u"][k][hi_rows]])
        a = -data["g"][k]
        t0 = time.perf_counter_ns()
        x = quadprog.solve_qp(H, a, C, b, 0)[0]
        times[k] = (time.perf_counter_ns() - t0) * 1e-3
        sols[k] = x
    return sols, times


def bench_proxsuite(
    ctrl: LinearMPC, data: dict, eps_abs: float, guess: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Replay the same QPs through a fresh ProxSuite workspace, as LinearMPC drives it."""
    q = ctrl.qp_data
    nz, nu, mnu = q.nz, ctrl.nu, ctrl.problem.m * ctrl.nu
    qp = proxqp.dense.QP(nz, 0, q.n_in, True)
    qp.settings.eps_abs = eps_abs
    qp.settings.eps_rel = 0.0
    qp.settings.initial_guess = {
        "shifted": proxqp.InitialGuess.WARM_START,
        "equality": proxqp.InitialGuess.EQUALITY_CONSTRAINED_INITIAL_GUESS,
        "cold": proxqp.InitialGuess.NO_INITIAL_GUESS,
    }[guess]
    n_in = q.n_in
    g = np.array(data["g"][0])
    lo = np.array(data["l"][0]) if n_in else None
    hi = np.array(data["u"][0]) if n_in else None
    G = q.G_in if n_in else None
    qp.init(q.H, g, None, None, G, lo, hi, q.l_box, q.u_box)
    n = len(data["g"])
    sols = np.zeros_like(data["z"])
    times = np.zeros(n)
    iters = np.zeros(n, dtype=int)
    zw = np.zeros(nz)
    for k in range(n):
        g[:] = data["g"][k]
        t0 = time.perf_counter_ns()
        if n_in:
            lo[:] = data["l"][k]
            hi[:] = data["u"][k]
            qp.update(g=g, l=lo, u=hi)
        else:
            qp.update(g=g)
        if guess == "shifted" and k > 0:
            qp.solve(zw, None, None)
        else:
            qp.solve()
        times[k] = (time.perf_counter_ns() - t0) * 1e-3
        x = qp.results.x
        sols[k] = x
        iters[k] = qp.results.info.iter
        zw[: mnu - nu] = x[nu:mnu]
        zw[mnu - nu : mnu] = x[mnu - nu : mnu]
        zw[mnu:] = x[mnu:]
    return sols, times, iters


def bench_osqp(ctrl: LinearMPC, data: dict) -> tuple[np.ndarray, np.ndarray]:
    import osqp

    q = ctrl.qp_data
    nz = q.nz
    A = np.vstack([np.eye(nz), q.G_in]) if q.n_in else np.eye(nz)
    big = 1e20  # OSQP's infinity
    lb = np.concatenate([np.maximum(q.l_box, -big), np.full(q.n_in, -big)])
    ub = np.concatenate([np.minimum(q.u_box, big), np.full(q.n_in, big)])
    prob = osqp.OSQP()
    prob.setup(
        sp.csc_matrix(np.triu(q.H)),
        np.array(data["g"][0]),
        sp.csc_matrix(A),
        lb.copy(),
        ub.copy(),
        verbose=False,
        eps_abs=1e-9,
        eps_rel=0.0,
        polish=False,  # OSQP 1.x prints a line per solve when polish finds nothing to do
        warm_starting=True,
        max_iter=20000,
    )
    n = len(data["g"])
    sols = np.zeros_like(data["z"])
    times = np.zeros(n)
    for k in range(n):
        lb[nz:] = np.maximum(data["l"][k], -big)
        ub[nz:] = np.minimum(data["u"][k], big)
        t0 = time.perf_counter_ns()
        if q.n_in:
            prob.update(q=data["g"][k], l=lb, u=ub)
        else:
            prob.update(q=data["g"][k])
        res = prob.solve()
        times[k] = (time.perf_counter_ns() - t0) * 1e-3
        sols[k] = res.x
    return sols, times


def bench_cvxpy(
    ctrl: LinearMPC, x_hats: np.ndarray, u_prevs: np.ndarray, steps: int, **solve_kw: object
) -> tuple:
    """A straightforward CVXPY formulation, rebuilt every step as a typical user writes it."""
    import cvxpy as cp

    pb = ctrl.problem
    pred = ctrl.qp_data.pred
    p, m, nu = pb.p, pb.m, pb.nu
    r = np.array([RigSpec.paper().hub.encoder_gain * THETA_REF, 0.0])
    R = np.tile(r, p)
    wy = np.tile(pb.output_weights / pb.output_scale, p)
    wdu = pb.move_weights / pb.input_scale
    times, firsts = [], []
    for k in range(steps):
        t0 = time.perf_counter_ns()
        U = cp.Variable((m, nu))
        Y = pred.Phi @ x_hats[k] + pred.Psi @ cp.vec(U.T, order="F")
        cost = cp.sum_squares(cp.multiply(wy, Y - R))
        prev = u_prevs[k]
        cons = []
        for j in range(m):
            cost += cp.sum_squares(cp.multiply(wdu, U[j] - prev))
            prev = U[j]
            cons += [U[j] >= pb.u_min, U[j] <= pb.u_max]
        prob = cp.Problem(cp.Minimize(cost), cons)
        prob.solve(**solve_kw)
        times.append((time.perf_counter_ns() - t0) * 1e-3)
        firsts.append(U.value[0].copy())
    return np.array(times), np.array(firsts), prob.solver_stats.solver_name


def best_of(repeats: int, fn, *args):
    """Run a timed replay ``repeats`` times; keep the pass with the lowest median time.

    The first return value of ``fn`` is the solutions, the second the per-QP times; the
    minimum over repeats is the usual way to keep other load on the machine out of a
    timing (every solver gets the same treatment).
    """
    best = None
    for _ in range(repeats):
        out = fn(*args)
        if best is None or np.median(out[1]) < np.median(best[1]):
            best = out
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3, help="closed-loop runs of 6 s (600 steps)")
    ap.add_argument("--cvxpy-steps", type=int, default=100, help="steps solved by CVXPY")
    ap.add_argument("--repeats", type=int, default=3, help="replays per solver (best kept)")
    args = ap.parse_args()

    rig = RigSpec.paper()
    predictor = AssumedModesModel(rig, n_modes=1).discretize(TS)
    plant = LinearPlant(AssumedModesModel(rig, n_modes=4))
    ctrl = LinearMPC(predictor)
    steps = 600
    closed_loop(ctrl, plant, 50)  # warm up caches and the allocator
    runs = [closed_loop(ctrl, plant, steps) for _ in range(args.runs)]
    data = runs[-1]
    step_us = np.concatenate([r["step_us"] for r in runs])
    solve_us = np.concatenate([r["solve_us"] for r in runs])
    q = ctrl.qp_data
    span = ctrl.problem.u_max - ctrl.problem.u_min
    scale = ctrl.problem.input_scale
    nu = ctrl.nu

    print(f"QP: {q.nz} variables (scaled inputs u(k..k+4)), box bounds, {q.n_in} general rows")
    print(f"closed loop: {args.runs} x {steps} steps of the 57 deg move on the 4-mode plant")
    print(
        f"LinearMPC.step (checks + estimator + QP update + solve): median {np.median(step_us):.1f}"
        f" us, p99 {np.percentile(step_us, 99):.1f} us, max {step_us.max():.1f} us"
    )
    print(
        f"  of which ProxSuite update + solve: median {np.median(solve_us):.1f} us, "
        f"p99 {np.percentile(solve_us, 99):.1f} us; iterations median "
        f"{np.median(data['iter']):.0f}, max {data['iter'].max()}; "
        f"failed solves {int((~data['solved']).sum())}"
    )

    exact, t_qp = best_of(args.repeats, bench_quadprog, ctrl, data)
    active = np.sum(np.any(np.isclose(exact, q.l_box) | np.isclose(exact, q.u_box), axis=1))
    print(f"QPs with an active input bound: {active} of {steps}")
    err = np.abs(data["z"][:, :nu] - exact[:, :nu]) * scale / span
    print(
        f"first-move error vs quadprog (exact active set), fraction of the input range: "
        f"max {err.max():.2e}, median {np.median(err):.2e}"
    )
    print(
        f"\nsame {steps} QPs, solver call only, best of {args.repeats} replays "
        "(median / p99 us, max first-move error / range):"
    )
    print(
        f"  quadprog (dense active set)        {np.median(t_qp):7.1f} / "
        f"{np.percentile(t_qp, 99):7.1f}"
    )
    rows = {}
    for guess, eps in (
        ("shifted", ctrl._qp.settings.eps_abs),
        ("equality", 1e-9),
        ("cold", 1e-9),
        ("shifted", 1e-6),
        ("shifted", 1e-8),
        ("shifted", 1e-10),
    ):
        sols, t, it = best_of(args.repeats, bench_proxsuite, ctrl, data, eps, guess)
        e = (np.abs(sols[:, :nu] - exact[:, :nu]) * scale / span).max()
        rows[(guess, eps)] = (np.median(t), e)
        print(
            f"  ProxSuite {guess:8s} eps_abs={eps:.0e}  {np.median(t):7.1f} / "
            f"{np.percentile(t, 99):7.1f}   {e:.1e}   (iter median {np.median(it):.0f})"
        )
    try:
        sols, t_osqp = best_of(args.repeats, bench_osqp, ctrl, data)
        e = (np.abs(sols[:, :nu] - exact[:, :nu]) * scale / span).max()
        print(
            f"  OSQP warm, in place, eps 1e-9      {np.median(t_osqp):7.1f} / "
            f"{np.percentile(t_osqp, 99):7.1f}   {e:.1e}"
        )
    except ImportError:
        print("  OSQP: not installed")
    t_cvx = None
    try:
        # x_hat and u(k-1) of each step, to rebuild the same QPs in CVXPY
        x_hats, u_prevs = _replay_states(ctrl, plant, args.cvxpy_steps)
        t_cvx, firsts, solver = bench_cvxpy(ctrl, x_hats, u_prevs, args.cvxpy_steps)
        e = (np.abs(firsts - data["z"][: args.cvxpy_steps, :nu] * scale) / span).max()
        print(
            f"  CVXPY rebuilt each step ({solver}) {np.median(t_cvx):9.1f} / "
            f"{np.percentile(t_cvx, 99):9.1f}   {e:.1e}   ({args.cvxpy_steps} steps)"
        )
    except ImportError:
        print("  CVXPY: not installed")

    print("\nother constraint sets, same move (LinearMPC.step, one run of 600 steps):")
    variants = {
        "rate bounds |dv_m| <= 5 V, |dv_p| <= 50 V": dict(du_min=(-5, -50), du_max=(5, 50)),
        "soft v_theta <= 1.02 set point (70 rows, inactive)": dict(
            y_max=(1.02 * ref_v_theta(rig), np.inf)
        ),
        "soft v_theta <= set point (70 rows, active)": dict(y_max=(ref_v_theta(rig), np.inf)),
    }
    for name, kw in variants.items():
        c = LinearMPC(predictor, **kw)
        d = closed_loop(c, plant, steps)
        print(
            f"  {name}: median {np.median(d['step_us']):.1f} us, p99 "
            f"{np.percentile(d['step_us'], 99):.1f} us, iterations max {d['iter'].max()}, "
            f"failed solves {int((~d['solved']).sum())}, relaxed QP sufficed "
            f"{int(d['relaxed'].sum())} of {steps}"
        )

    t_px = rows[("shifted", ctrl._qp.settings.eps_abs)][0]
    print("\ntargets (issue 4):")
    checks = [
        ("whole step median <= 30 us", np.median(step_us), np.median(step_us) <= 30.0),
        ("ProxSuite solve <= 2 x quadprog", t_px / np.median(t_qp), t_px <= 2 * np.median(t_qp)),
        ("first-move error < 1e-6 of the range", err.max(), err.max() < 1e-6),
    ]
    if t_cvx is not None:
        ratio = np.median(t_cvx) / np.median(step_us)
        checks.append((">= 100 x faster than CVXPY", ratio, ratio >= 100.0))
    for name, value, ok in checks:
        print(f"  {'PASS' if ok else 'FAIL'}  {name}: {value:.3g}")


def ref_v_theta(rig: RigSpec) -> float:
    """The 57 degree set point on the encoder, V (G8)."""
    return rig.hub.encoder_gain * THETA_REF


def _replay_states(ctrl: LinearMPC, plant: LinearPlant, steps: int) -> tuple:
    ref = np.array([plant.model.rig.hub.encoder_gain * THETA_REF, 0.0])
    plant.reset()
    ctrl.reset()
    y = np.zeros(2)
    x_hats, u_prevs = [], []
    u_prev = np.zeros(ctrl.nu)
    for _ in range(steps):
        u = ctrl.step(y, ref)
        x_hats.append(ctrl.last.x_hat)
        u_prevs.append(u_prev)
        u_prev = u
        y = plant.step(u, TS)
    return np.array(x_hats), np.array(u_prevs)


if __name__ == "__main__":
    main()
