"""Benchmark of the ProxSuite MPC on the paper's problem (issues 4 and 13).

Closed loop: the 4-mode LinearPlant, the paper's MPC (``studies.controllers.make_mpc`` on
the 1-mode predictor, p = 70, m = 5, Ts = 0.01 s), the 57 degree move (G8), 600 steps.
Prints, with the machine load:

* per-step time of ``LinearMPC.step`` (checks, estimator, QP data, solve) for four
  constraint sets: the input box only, rate bounds |dv_m| <= 5 V, |dv_p| <= 50 V, a soft
  bound v_theta <= 1.02 set point (inactive) and v_theta <= set point (active);
* the same QPs replayed through a fresh ProxSuite solver (``mpc.ProxQPSolver``, warm
  started as LinearMPC does) and through quadprog (an exact dense active-set solver),
  OSQP (warm, updated in place) and a straightforward CVXPY formulation rebuilt each
  step; first-move errors against quadprog, in fractions of the input range;
* ProxSuite with other initial guesses and tolerances on the box-only QPs;
* the paper job (``python -m studies paper``) in subprocesses, as its entry point runs it
  (one BLAS thread, ``studies._blas``) and with two BLAS threads forced (as it ran before):
  the largest MPC step and how many steps took over 1 ms (issue 13: single 4 ms steps);
* the targets of issues 4 and 13 with PASS/FAIL.

Optional dependencies: quadprog, osqp, cvxpy (the ``bench`` extra). Run::

    python benchmarks/bench_mpc.py [--runs 3] [--repeats 3] [--cvxpy-steps 100] [--no-paper]
"""

from __future__ import annotations

import argparse
import gc
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from studies._blas import limit_blas_threads

_BLAS_SET_HERE = limit_blas_threads()  # one BLAS thread, before numpy is imported (studies._blas)

import numpy as np  # noqa: E402
import scipy.sparse as sp  # noqa: E402

from fem_plant.rig import RigSpec  # noqa: E402
from mpc import PROXSUITE_BUILD, LinearMPC, ProxQPSolver  # noqa: E402
from mpc.qp_solver import QPWorkspace  # noqa: E402
from reduced_model import AssumedModesModel, LinearPlant  # noqa: E402
from studies.controllers import make_mpc  # noqa: E402

TS = 0.01
THETA_REF = 0.9948  # rad, 57 deg (G8)
STEPS = 600


def closed_loop(ctrl: LinearMPC, plant: LinearPlant, steps: int) -> dict[str, np.ndarray]:
    """Run the 57 degree move; return per-step times, iterations, QP data and solutions."""
    ref = np.array([plant.model.rig.hub.encoder_gain * THETA_REF, 0.0])
    plant.reset()
    ctrl.reset()
    y = np.zeros(2)
    q = ctrl.qp_data
    out = {
        "step_us": np.zeros(steps),
        "solve_us": np.zeros(steps),
        "iter": np.zeros(steps, dtype=int),
        "g": np.zeros((steps, q.nz)),
        "l": np.zeros((steps, q.n_in)),
        "u": np.zeros((steps, q.n_in)),
        "z": np.zeros((steps, q.nz)),
        "solved": np.zeros(steps, dtype=bool),
        "method": np.empty(steps, dtype=object),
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
            out["method"][k] = rec.qp_method
            out["g"][k], out["l"][k], out["u"][k] = ctrl.last_qp()
            out["z"][k] = ctrl.last_solution
    finally:
        gc.enable()
    return out


def best_of(repeats: int, fn, *args):
    """Run a timed replay ``repeats`` times; keep the pass with the lowest median time.

    The first return value of ``fn`` is the solutions, the second the per-QP times; the
    minimum over repeats keeps other load on the machine out of a timing (every solver
    gets the same treatment).
    """
    best = None
    for _ in range(repeats):
        out = fn(*args)
        if best is None or np.median(out[1]) < np.median(best[1]):
            best = out
    return best


def replay_solver(ctrl: LinearMPC, data: dict, solver: ProxQPSolver) -> tuple:
    """The recorded QPs through a fresh workspace of ``solver``, warm started like LinearMPC
    (the previous solution shifted by one step); returns solutions, times, iterations."""
    ws: QPWorkspace = solver.build(ctrl.qp_data)
    nu, mnu = ctrl.nu, ctrl.problem.m * ctrl.nu
    n = len(data["g"])
    sols = np.zeros_like(data["z"])
    times = np.zeros(n)
    iters = np.zeros(n, dtype=int)
    zw = np.zeros(ctrl.qp_data.nz)
    for k in range(n):
        g, lo, hi = data["g"][k], data["l"][k], data["u"][k]
        t0 = time.perf_counter_ns()
        res = ws.solve(g, lo, hi, zw)
        times[k] = (time.perf_counter_ns() - t0) * 1e-3
        x = res.x
        sols[k] = x
        iters[k] = res.iterations
        zw[: mnu - nu] = x[nu:mnu]
        zw[mnu - nu : mnu] = x[mnu - nu : mnu]
        zw[mnu:] = x[mnu:]
    return sols, times, iters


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


def replay_quadprog(ctrl: LinearMPC, data: dict) -> tuple[np.ndarray, np.ndarray]:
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


def replay_osqp(ctrl: LinearMPC, data: dict) -> tuple[np.ndarray, np.ndarray]:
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


def replay_cvxpy(ctrl: LinearMPC, x_hats: np.ndarray, u_prevs: np.ndarray, steps: int) -> tuple:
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
        prob.solve()
        times.append((time.perf_counter_ns() - t0) * 1e-3)
        firsts.append(U.value[0].copy())
    return np.array(times), np.array(firsts), prob.solver_stats.solver_name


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


def paper_max_step(blas_threads: str | None) -> tuple[float, int, int, float]:
    """The paper job in a subprocess; (max MPC step in us, steps > 1 ms, steps, wall s).

    ``blas_threads`` None: the entry point's own choice (``studies._blas``: one thread
    unless the user's environment says otherwise); else that many threads forced.
    """
    env = dict(os.environ, RERUN_ANALYTICS="0", MPLBACKEND="Agg")
    for var in _BLAS_SET_HERE:  # what this script set is not the user's setting
        env.pop(var, None)
    if blas_threads is not None:
        for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
            env[var] = blas_threads
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        subprocess.run(
            [sys.executable, "-m", "studies", "paper", "--out", tmp, "--quiet"],
            check=True,
            env=env,
            capture_output=True,
        )
        wall = time.perf_counter() - t0
        steps = np.concatenate(
            [np.load(f)["step_time_us"] for f in sorted(Path(tmp, "runs").glob("*_mpc.npz"))]
        )
    return float(steps.max()), int((steps > 1000.0).sum()), len(steps), wall


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3, help="closed-loop runs per constraint set")
    ap.add_argument("--cvxpy-steps", type=int, default=100, help="steps solved by CVXPY")
    ap.add_argument("--repeats", type=int, default=3, help="replays per solver (best kept)")
    ap.add_argument("--no-paper", action="store_true", help="skip the paper-job runs")
    args = ap.parse_args()
    load = os.getloadavg()
    print(
        f"machine: {os.cpu_count()} cores, load average {load[0]:.2f} {load[1]:.2f} "
        f"{load[2]:.2f} (1, 5, 15 min); ProxSuite build {PROXSUITE_BUILD}"
    )

    rig = RigSpec.paper()
    predictor = AssumedModesModel(rig, n_modes=1).discretize(TS)
    plant = LinearPlant(AssumedModesModel(rig, n_modes=4))
    ref = rig.hub.encoder_gain * THETA_REF
    variants = {
        "box": {},
        "rate": {"du_min": (-5.0, -50.0), "du_max": (5.0, 50.0)},
        "soft inactive": {"y_max": (1.02 * ref, np.inf)},
        "soft active": {"y_max": (ref, np.inf)},
    }
    labels = {
        "box": "input box only",
        "rate": "rate bounds |dv_m| <= 5 V, |dv_p| <= 50 V (10 rows)",
        "soft inactive": "soft v_theta <= 1.02 set point (70 rows, inactive)",
        "soft active": "soft v_theta <= set point (70 rows, active)",
    }
    res: dict[str, dict] = {}
    print(f"\nclosed loop, 57 deg move, {args.runs} x {STEPS} steps each (LinearMPC.step):")
    for name, kw in variants.items():
        ctrl = make_mpc(rig, predictor, **kw)
        closed_loop(ctrl, plant, 50)  # warm up caches and the allocator
        runs = [closed_loop(ctrl, plant, STEPS) for _ in range(args.runs)]
        step = np.concatenate([r["step_us"] for r in runs])
        solve = np.concatenate([r["solve_us"] for r in runs])
        data = runs[-1]
        methods = {m: int((data["method"] == m).sum()) for m in sorted(set(data["method"]))}
        res[name] = {"ctrl": ctrl, "data": data, "step": step}
        print(
            f"  {labels[name]}: median {np.median(step):.1f} us, p99 "
            f"{np.percentile(step, 99):.1f} us, max {step.max():.1f} us; solve median "
            f"{np.median(solve):.1f} us; iterations median {np.median(data['iter']):.0f}, max "
            f"{data['iter'].max()}; failed {int((~data['solved']).sum())}; {methods}"
        )

    span = rig.amplifier.upper - rig.amplifier.lower
    nu = 2
    print(
        f"\nsame QPs replayed, solver call only, best of {args.repeats} "
        "(median / p99 us; max first-move error vs quadprog / input range):"
    )
    ratios, errors = {}, {}
    try:
        import quadprog  # noqa: F401

        have_qp = True
    except ImportError:
        have_qp = False
        print("  quadprog not installed: no exact reference")
    for name in ("box", "rate", "soft active"):
        ctrl, data = res[name]["ctrl"], res[name]["data"]
        px, t_px, it = best_of(args.repeats, replay_solver, ctrl, data, ProxQPSolver())
        line = (
            f"  {name:12s} ProxSuite (ProxQPSolver) {np.median(t_px):7.1f} / "
            f"{np.percentile(t_px, 99):7.1f}  (iterations median {np.median(it):.0f})"
        )
        if have_qp:
            ex, t_q = best_of(args.repeats, replay_quadprog, ctrl, data)
            err = (np.abs(px[:, :nu] - ex[:, :nu]) * ctrl.problem.input_scale / span).max()
            err_loop = (
                np.abs(data["z"][:, :nu] - ex[:, :nu]) * ctrl.problem.input_scale / span
            ).max()
            ratios[name] = np.median(t_px) / np.median(t_q)
            errors[name] = max(err, err_loop)
            line += (
                f"; quadprog {np.median(t_q):6.1f} / {np.percentile(t_q, 99):6.1f}; ratio "
                f"{ratios[name]:.2f}; first-move error {errors[name]:.1e}"
            )
        print(line)
    if "soft active" in res:
        ctrl, data = res["soft active"]["ctrl"], res["soft active"]["data"]
        full = ProxQPSolver(working_set=False)
        px, t_px, it = best_of(args.repeats, replay_solver, ctrl, data, full)
        print(
            f"  soft active, ProxSuite on the full QP (no working set): {np.median(t_px):.1f} / "
            f"{np.percentile(t_px, 99):.1f} us, iterations median {np.median(it):.0f}, max "
            f"{it.max()}"
        )

    ctrl, data = res["box"]["ctrl"], res["box"]["data"]
    if have_qp:
        exact, _ = replay_quadprog(ctrl, data)
        print("\nbox-only QPs, other ProxSuite settings (median / p99 us, first-move error):")
        for guess, eps in (
            ("shifted", 1e-9),
            ("equality", 1e-9),
            ("cold", 1e-9),
            ("shifted", 1e-6),
            ("shifted", 1e-8),
            ("shifted", 1e-10),
        ):
            solver = ProxQPSolver.with_settings(eps_abs=eps, initial_guess=guess)  # type: ignore[arg-type]
            sols, t, it = best_of(args.repeats, replay_solver, ctrl, data, solver)
            e = (np.abs(sols[:, :nu] - exact[:, :nu]) * ctrl.problem.input_scale / span).max()
            print(
                f"  {guess:8s} eps_abs={eps:.0e}  {np.median(t):7.1f} / {np.percentile(t, 99):7.1f}"
                f"   {e:.1e}   (iterations median {np.median(it):.0f})"
            )
        try:
            sols, t_osqp = best_of(args.repeats, replay_osqp, ctrl, data)
            e = (np.abs(sols[:, :nu] - exact[:, :nu]) * ctrl.problem.input_scale / span).max()
            print(
                f"  OSQP warm, in place, eps 1e-9 {np.median(t_osqp):7.1f} / "
                f"{np.percentile(t_osqp, 99):7.1f}   {e:.1e}"
            )
        except ImportError:
            print("  OSQP: not installed")
    t_cvx = None
    try:
        x_hats, u_prevs = _replay_states(ctrl, plant, args.cvxpy_steps)
        t_cvx, firsts, solver_name = replay_cvxpy(ctrl, x_hats, u_prevs, args.cvxpy_steps)
        e = (
            np.abs(firsts - data["z"][: args.cvxpy_steps, :nu] * ctrl.problem.input_scale) / span
        ).max()
        print(
            f"  CVXPY rebuilt each step ({solver_name}) {np.median(t_cvx):9.1f} / "
            f"{np.percentile(t_cvx, 99):9.1f}   {e:.1e}   ({args.cvxpy_steps} steps)"
        )
    except ImportError:
        print("  CVXPY: not installed")

    paper = {}
    if not args.no_paper:
        print("\npaper job (python -m studies paper, reduced + FEM MPC runs, 1000 steps):")
        for label, threads in (
            ("entry point's default", None),
            ("BLAS threads forced to 2, as before the entry point set 1", "2"),
        ):
            mx, n_slow, n, wall = paper_max_step(threads)
            paper[label] = mx
            print(
                f"  {label}: max step {mx:.0f} us, steps over 1 ms {n_slow} of {n} "
                f"(job {wall:.1f} s)"
            )

    step = {k: v["step"] for k, v in res.items()}
    max_all = max(float(v.max()) for v in step.values())
    checks = [
        ("issue 4: box-only step median <= 30 us", np.median(step["box"]), 30.0),
        ("issue 13: soft-active step median <= 80 us", np.median(step["soft active"]), 80.0),
        ("issue 13: soft-active step p99 <= 400 us", np.percentile(step["soft active"], 99), 400),
        ("issue 13: rate-bounded step median <= 50 us", np.median(step["rate"]), 50.0),
        ("issue 13: max over all benchmark steps <= 1000 us", max_all, 1000.0),
    ]
    if "soft active" in ratios:
        checks.append(
            ("issue 13: ProxSuite / quadprog on the soft QPs <= 2", ratios["soft active"], 2.0)
        )
        checks.append(
            (
                "issue 13: soft-active first move vs quadprog <= 1e-6 of the range",
                errors["soft active"],
                1e-6,
            )
        )
        checks.append(("issue 4: ProxSuite / quadprog on the box QPs <= 2", ratios["box"], 2.0))
    if "entry point's default" in paper:  # the target is on the job as it is run
        checks.append(
            ("issue 13: paper job max step <= 1000 us", paper["entry point's default"], 1000.0)
        )
    if t_cvx is not None:
        ratio = np.median(t_cvx) / np.median(step["box"])
        checks.append(("issue 4: >= 100 x faster than CVXPY (CVXPY / step)", -ratio, -100.0))
    load = os.getloadavg()
    print(f"\ntargets (load average now {load[0]:.2f}):")
    for name, value, limit in checks:
        ok = value <= limit
        shown = -value if "CVXPY" in name else value
        print(f"  {'PASS' if ok else 'FAIL'}  {name}: {shown:.3g}")


if __name__ == "__main__":
    main()
