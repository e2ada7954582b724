"""The linear MPC: condensed QP over the m moves, solved by ProxSuite's dense solver.

Build once (:func:`mpc.condensed.build_condensed_qp`), then per step: estimate, update
the gradient (and the inequality bounds, if any), warm start from the previous plan
shifted by one step, solve, check the status, apply the first input.
"""

from __future__ import annotations

from dataclasses import dataclass
from math import isfinite
from time import perf_counter_ns

import numpy as np
from numpy.typing import ArrayLike
from proxsuite import proxqp

from mpc import defaults
from mpc._checks import FloatArray, as_positive_float, as_positive_int, frozen
from mpc.condensed import CondensedQP, build_condensed_qp
from mpc.errors import MPCError
from mpc.estimator import Estimator, KalmanEstimator, read_model
from mpc.problem import MPCProblem

__all__ = ["LinearMPC", "MPCStep"]

_SOLVED = proxqp.PROXQP_SOLVED


@dataclass(frozen=True, eq=False)
class MPCStep:
    """Record of one controller step (copies; safe to keep).

    Attributes
    ----------
    u : ndarray, shape (nu,)
        Input applied at step k, V.
    planned_inputs : ndarray, shape (m, nu)
        The plan u(k..k+m-1), V (after a failed solve: the fallback plan).
    planned_moves : ndarray, shape (m, nu)
        The moves du(k+j) = u(k+j) - u(k+j-1), V per sample.
    predicted_outputs : ndarray, shape (p, ny)
        Predicted outputs y(k+1..k+p) under the plan, V.
    x_hat : ndarray, shape (n_x,)
        Filtered estimate x_hat(k|k) of the estimator's prediction-model state.
    status : str
        ProxSuite status name, e.g. ``"PROXQP_SOLVED"``.
    solved : bool
        True if the QP was solved and its solution used; False: fallback applied.
    iterations : int
        ProxSuite iterations (relaxed and full QP together).
    solve_time_us : float
        Wall time of ProxSuite's update + solve calls, microseconds.
    step_time_us : float
        Wall time of the whole step (checks, estimator, QP update, solve), microseconds.
    relaxed : bool
        With general rows (rate or output bounds): True if the relaxed QP (input box only)
        already met every row, so the full QP was not solved. False otherwise.
    """

    u: FloatArray
    planned_inputs: FloatArray
    planned_moves: FloatArray
    predicted_outputs: FloatArray
    x_hat: FloatArray
    status: str
    solved: bool
    iterations: int
    solve_time_us: float
    step_time_us: float
    relaxed: bool = False


class LinearMPC:
    """Linear MPC with cost (35), hard input bounds, soft output bounds, on ProxSuite.

    Parameters
    ----------
    model : object
        Discrete prediction model with ``A`` (n, n), ``B`` (n, nu), ``C`` (ny, n),
        ``D`` = 0 and ``Ts`` > 0 s, e.g. ``AssumedModesModel(rig, 1).discretize(0.01)``.
        All its outputs are measured outputs.
    p, m : int, optional
        Prediction and control horizons, steps (default 70 and 5, the paper; with
        Ts = 0.01 s p spans 0.7 s, G5). Inputs k + j for j >= m hold the last move.
    output_weights, move_weights, input_weights, input_target : array_like, optional
        Diagonals of W_y (ny,), W_du (nu,), W_u (nu,) on scaled quantities and the input
        target (nu,) V; see :class:`mpc.MPCProblem`. Defaults: 1, the tuned
        :data:`mpc.defaults.MOVE_WEIGHTS` (G6), 0, 0.
    u_min, u_max : array_like, shape (nu,), optional
        Hard input bounds, V. Default (-50, -200), (50, 200) (G8).
    du_min, du_max : array_like, shape (nu,), optional
        Hard rate bounds, V per sample. Default none.
    y_min, y_max : array_like, shape (ny,), optional
        Soft output bounds, V. Default none.
    input_scale, output_scale : array_like, optional
        Scale factors (nu,), (ny,), V. Defaults :data:`mpc.defaults.INPUT_SCALE` and
        :data:`mpc.defaults.OUTPUT_SCALE`.
    soft_weight : float, optional
        Slack penalty of the soft output bounds (scaled units).
    estimator : Estimator, optional
        State estimator (see :class:`mpc.estimator.Estimator`). Default
        ``KalmanEstimator(model)``: steady-state Kalman filter with MATLAB's default
        output-disturbance integrators.
    eps_abs : float, optional
        ProxSuite absolute tolerance on the (scaled) residuals. Default
        :data:`mpc.defaults.EPS_ABS`, chosen by the first-move error measured against an
        exact active-set solution (see ``docs/controller.md``).
    eps_rel : float, optional
        ProxSuite relative tolerance, default 0.
    max_iter : int, optional
        ProxSuite iteration limit per solve. Default :data:`mpc.defaults.MAX_ITER`.
    initial_guess : {"shifted", "equality", "cold"}, optional
        How each solve starts. ``"shifted"`` (default): ProxSuite's WARM_START from the
        previous plan shifted by one step (last input repeated), primal only (see the
        note in ``step``). ``"equality"``: ProxSuite's EQUALITY_CONSTRAINED_INITIAL_GUESS
        (for a box-only QP the unconstrained minimizer). ``"cold"``: NO_INITIAL_GUESS.
        The benchmark (``benchmarks/bench_mpc.py``) compares them.

    Raises
    ------
    MPCError
        Naming the argument, for any invalid argument (see :class:`mpc.MPCProblem`).
    """

    #: None (default): input bounds through ProxSuite's box interface; False: as general
    #: rows instead (kept for the benchmark's comparison).
    _BOX_WITH_ROWS: bool | None = None

    def __init__(
        self,
        model: object,
        p: int = defaults.HORIZON_P,
        m: int = defaults.HORIZON_M,
        *,
        output_weights: ArrayLike | None = None,
        move_weights: ArrayLike | None = None,
        input_weights: ArrayLike | None = None,
        input_target: ArrayLike | None = None,
        u_min: ArrayLike | None = None,
        u_max: ArrayLike | None = None,
        du_min: ArrayLike | None = None,
        du_max: ArrayLike | None = None,
        y_min: ArrayLike | None = None,
        y_max: ArrayLike | None = None,
        input_scale: ArrayLike | None = None,
        output_scale: ArrayLike | None = None,
        soft_weight: float = defaults.SOFT_WEIGHT,
        estimator: Estimator | None = None,
        eps_abs: float = defaults.EPS_ABS,
        eps_rel: float = 0.0,
        max_iter: int = defaults.MAX_ITER,
        initial_guess: str = "shifted",
    ) -> None:
        _, B, C, Ts, _ = read_model(model)
        nu, ny = B.shape[1], C.shape[0]
        self.problem = MPCProblem(
            nu=nu,
            ny=ny,
            Ts=Ts,
            p=p,
            m=m,
            output_weights=output_weights,  # type: ignore[arg-type]
            move_weights=move_weights,  # type: ignore[arg-type]
            input_weights=input_weights,  # type: ignore[arg-type]
            input_target=input_target,  # type: ignore[arg-type]
            u_min=u_min,  # type: ignore[arg-type]
            u_max=u_max,  # type: ignore[arg-type]
            du_min=du_min,  # type: ignore[arg-type]
            du_max=du_max,  # type: ignore[arg-type]
            y_min=y_min,  # type: ignore[arg-type]
            y_max=y_max,  # type: ignore[arg-type]
            input_scale=input_scale,  # type: ignore[arg-type]
            output_scale=output_scale,  # type: ignore[arg-type]
            soft_weight=soft_weight,
        )
        if estimator is None:
            estimator = KalmanEstimator(model)
        self.estimator = _check_estimator(estimator, nu, ny, Ts)
        self.qp_data: CondensedQP = build_condensed_qp(
            self.problem, self.estimator.A, self.estimator.B, self.estimator.C
        )
        eps_abs = as_positive_float("eps_abs", eps_abs)
        if not np.isfinite(float(eps_rel)) or float(eps_rel) < 0.0:
            raise MPCError(f"eps_rel: expected a finite float >= 0, got {eps_rel!r}")
        max_iter = as_positive_int("max_iter", max_iter)
        self.Ts = Ts
        guesses = {
            "shifted": proxqp.InitialGuess.WARM_START,
            "equality": proxqp.InitialGuess.EQUALITY_CONSTRAINED_INITIAL_GUESS,
            "cold": proxqp.InitialGuess.NO_INITIAL_GUESS,
        }
        if initial_guess not in guesses:
            raise MPCError(
                f"initial_guess: expected one of {sorted(guesses)}, got {initial_guess!r}"
            )
        self.initial_guess = initial_guess
        self.warm_start = initial_guess == "shifted"

        q = self.qp_data
        pb = self.problem
        self._nu, self._ny, self._p, self._m = nu, ny, pb.p, pb.m
        self._nx = self.estimator.A.shape[0]
        self._mnu = pb.m * nu
        nz = q.nz
        nxu = self._nx + nu
        # The input bounds are constant: ProxSuite's box interface (or, for comparison, rows).
        self._box = True if self._BOX_WITH_ROWS is None else self._BOX_WITH_ROWS
        if self._box or q.n_in == 0:
            G_in, lo0, hi0 = q.G_in, q.in_lo0, q.in_hi0
            lo_w = np.hstack([q.in_lo_x, q.in_lo_u])
            hi_w = np.hstack([q.in_hi_x, q.in_hi_u])
        else:
            G_in = np.vstack([np.eye(nz), q.G_in])
            lo0 = np.concatenate([q.l_box, q.in_lo0])
            hi0 = np.concatenate([q.u_box, q.in_hi0])
            lo_w = np.vstack([np.zeros((nz, nxu)), np.hstack([q.in_lo_x, q.in_lo_u])])
            hi_w = np.vstack([np.zeros((nz, nxu)), np.hstack([q.in_hi_x, q.in_hi_u])])
        self._nz, self._n_in = nz, G_in.shape[0]
        self._qp = proxqp.dense.QP(nz, 0, self._n_in, self._box)
        st = self._qp.settings
        st.eps_abs = eps_abs
        st.eps_rel = float(eps_rel)
        st.max_iter = max_iter
        st.initial_guess = guesses[initial_guess]
        st.verbose = False
        # The QP is feasible by construction (a non-empty box, rate bounds that admit a zero
        # move, slack on the output bounds), so an infeasibility verdict is always false;
        # ProxSuite 0.8's default certificate tolerance (1e-4) gave such false verdicts on
        # warm-started rate-bounded and soft-bounded QPs
        # (tests/test_mpc_qp.py::test_warm_started_steps_match_brute_force).
        st.eps_primal_inf = 0.0
        self._g = np.array(q.g0)
        self._lo = np.array(lo0)
        self._hi = np.array(hi0)
        G = G_in if self._n_in else None
        lo = self._lo if self._n_in else None
        hi = self._hi if self._n_in else None
        if self._box:
            self._qp.init(q.H, self._g, None, None, G, lo, hi, q.l_box, q.u_box)
        else:
            self._qp.init(q.H, self._g, None, None, G, lo, hi)
        # relaxed QP (input box only) tried first when there are general rows
        self._relaxed_used = False
        if self._n_in:
            mnu = self._mnu
            self._qp_relaxed = proxqp.dense.QP(mnu, 0, 0, True)
            rs = self._qp_relaxed.settings
            rs.eps_abs = eps_abs
            rs.eps_rel = float(eps_rel)
            rs.max_iter = max_iter
            rs.initial_guess = guesses[initial_guess]
            rs.verbose = False
            self._g_u = self._g[:mnu]  # a view: the relaxed QP's gradient
            self._qp_relaxed.init(
                np.ascontiguousarray(q.H[:mnu, :mnu]),
                np.array(self._g_u),
                None,
                None,
                None,
                None,
                None,
                np.array(q.l_box[:mnu]),
                np.array(q.u_box[:mnu]),
            )
            self._G_rows_u = frozen(np.ascontiguousarray(G_in[:, :mnu]))
            self._rows = np.zeros(self._n_in)
            self._z_relaxed = np.zeros(nz)
            # a row met to 10 eps_abs (scaled units) counts as met
            self._row_tol = 10.0 * eps_abs
        # hot-loop buffers
        self._w = np.zeros(self._nx + nu + ny)
        self._wx = self._w[: self._nx + nu]
        self._in_lo_w = frozen(lo_w)
        self._in_hi_w = frozen(hi_w)
        self._has_g0 = bool(np.any(q.g0 != 0.0))
        self._z = np.zeros(q.nz)  # current plan (scaled)
        self._z_ws = np.zeros(q.nz)  # warm start
        self._z_ws_u = self._z_ws[: self._mnu]  # its inputs part (relaxed QP), a view
        self._su = frozen(np.array(pb.input_scale))
        self._u_min = pb.u_min
        self._u_max = pb.u_max
        self._du_min = pb.du_min
        self._du_max = pb.du_max
        self._u_prev = self._w[self._nx : self._nx + nu]  # u(k-1), a view into w
        self._u_km1 = np.zeros(nu)
        self._G_w = q.G_w
        self._G_xu = frozen(np.hstack([q.G_x, q.G_u]))
        self._G_R = q.G_R
        self._g0 = q.g0
        self._in_lo0 = frozen(np.array(lo0))
        self._in_hi0 = frozen(np.array(hi0))
        self._use_ws = False
        self._rate = self.problem.has_rate_bounds
        self._status = proxqp.PROXQP_NOT_RUN
        self._solved = False
        self._iter = 0
        self._solve_us = 0.0
        self._step_us = 0.0
        self._k = 0
        self.reset()

    # ------------------------------------------------------------------ interface
    @property
    def nu(self) -> int:
        """Number of inputs."""
        return self._nu

    @property
    def ny(self) -> int:
        """Number of (measured) outputs."""
        return self._ny

    def reset(self, u0: ArrayLike | None = None) -> None:
        """Restart: estimator reset, previous input ``u0`` (shape (nu,), V, default 0).

        Raises
        ------
        MPCError
            Naming ``u0`` if it has the wrong shape, is not finite or is outside the bounds.
        """
        nu = self._nu
        if u0 is None:
            u = np.clip(np.zeros(nu), self._u_min, self._u_max)
        else:
            u = np.asarray(u0, dtype=float)
            if u.shape != (nu,) or not np.all(np.isfinite(u)):
                raise MPCError(f"u0: expected {nu} finite values in V, got {np.shape(u0)}")
            if np.any(u < self._u_min) or np.any(u > self._u_max):
                raise MPCError(f"u0: outside the input bounds, got {u.tolist()}")
        self._u_prev[:] = u
        self.estimator.reset()
        self._z[: self._mnu] = np.tile(u / self._su, self._m)
        if self._nz > self._mnu:
            self._z[self._mnu :] = 0.0
        self._z_ws[:] = self._z
        # the first solve after a reset is not warm started: ProxSuite 0.8 given a warm
        # start before any solve of the workspace hit its iteration limit (2.6 s) on a
        # rate-bounded test QP
        self._use_ws = False
        self._status = proxqp.PROXQP_NOT_RUN
        self._solved = False
        self._iter = 0
        self._solve_us = 0.0
        self._step_us = 0.0
        self._w[: self._nx] = 0.0
        self._k = 0

    def step(self, y_measured: ArrayLike, reference: ArrayLike) -> FloatArray:
        """One control step: estimate, solve the QP, return u(k).

        Parameters
        ----------
        y_measured : array_like, shape (ny,)
            Measured outputs y(k), V (for the paper's model [v_theta, v_oc]).
        reference : array_like, shape (ny,) or (p, ny)
            Constant set point, or a preview r(k+1), ..., r(k+p), V.

        Returns
        -------
        ndarray, shape (nu,)
            Input to apply over [k, k+1), V, always finite and within the bounds.

        Raises
        ------
        MPCError
            Naming ``y_measured`` or ``reference`` for a wrong shape, NaN or inf.
        """
        t0 = perf_counter_ns()
        ny = self._ny
        y = np.asarray(y_measured, dtype=float)
        if y.shape != (ny,):
            raise MPCError(f"y_measured: expected shape ({ny},), got {y.shape}")
        # one dot product flags NaN and inf; the exact test runs only if it is not finite
        if not isfinite(y.dot(y)) and not np.isfinite(y).all():
            raise MPCError(f"y_measured: contains NaN or inf: {y.tolist()}")
        r = np.asarray(reference, dtype=float)
        if r.shape == (ny,):
            preview = False
        elif r.shape == (self._p, ny):
            preview = True
            r = r.ravel()
        else:
            raise MPCError(f"reference: expected shape ({ny},) or ({self._p}, {ny}), got {r.shape}")
        if not isfinite(r.dot(r)) and not np.isfinite(r).all():
            raise MPCError("reference: contains NaN or inf")

        # estimate x_hat(k|k); w = [x_hat; u(k-1); r] (u(k-1) lives in w already)
        w = self._w
        nx, nu = self._nx, self._nu
        w[:nx] = self.estimator.correct(y)
        g = self._g
        if preview:
            np.dot(self._G_xu, self._wx, out=g)
            g += self._G_R @ r
        else:
            w[nx + nu :] = r
            np.dot(self._G_w, w, out=g)
        if self._has_g0:
            g += self._g0
        ts = perf_counter_ns()
        if self._n_in:
            x, status, iters = self._solve_with_rows(g)
        else:
            self._qp.update(g=g)
            res = self._solve(self._qp, self._z_ws)
            x = res.x
            status = res.info.status
            iters = res.info.iter
        te = perf_counter_ns()
        self._status = status
        self._iter = iters
        self._solve_us = (te - ts) * 1e-3
        z = self._z
        self._u_km1[:] = self._u_prev
        if status == _SOLVED and isfinite(x.dot(x)):
            z[:] = x
            u = z[:nu] * self._su
            # ProxSuite meets the bounds to eps_abs only; clip so u is exactly within them
            if self._rate:
                np.clip(u, self._u_km1 + self._du_min, self._u_km1 + self._du_max, out=u)
            np.minimum(u, self._u_max, out=u)
            np.maximum(u, self._u_min, out=u)
            self._solved = True
        else:
            u = self._fallback()
            self._solved = False
        self.estimator.predict(u)
        self._u_prev[:] = u
        # warm start for the next step: the plan shifted by one step, last input held
        mnu = self._mnu
        zw = self._z_ws
        zw[: mnu - nu] = z[nu:mnu]
        zw[mnu - nu : mnu] = z[mnu - nu : mnu]
        if self._nz > mnu:
            zw[mnu:] = z[mnu:]
        self._use_ws = self.warm_start
        self._k += 1
        self._step_us = (perf_counter_ns() - t0) * 1e-3
        return u

    def _solve_with_rows(self, g: FloatArray) -> tuple[FloatArray, object, int]:
        """Solve a QP with general rows (rate or output bounds); return (z, status, iters).

        First the relaxed QP (the input box only, slack 0): if its solution meets every row,
        it is the optimum of the full QP too (the full QP only adds constraints, and a zero
        slack costs nothing), which is exact and much cheaper while the rows are inactive.
        Otherwise the full QP is solved.
        """
        np.dot(self._in_lo_w, self._wx, out=self._lo)
        self._lo += self._in_lo0
        np.dot(self._in_hi_w, self._wx, out=self._hi)
        self._hi += self._in_hi0
        self._qp_relaxed.update(g=self._g_u)
        res = self._solve(self._qp_relaxed, self._z_ws_u)
        x = res.x
        iters = res.info.iter
        if res.info.status == _SOLVED and isfinite(x.dot(x)):
            rows = self._rows
            np.dot(self._G_rows_u, x, out=rows)
            tol = self._row_tol
            if (rows >= self._lo - tol).all() and (rows <= self._hi + tol).all():
                self._z_relaxed[: self._mnu] = x
                self._relaxed_used = True
                return self._z_relaxed, _SOLVED, iters
        self._relaxed_used = False
        self._qp.update(g=g, l=self._lo, u=self._hi)
        res = self._solve(self._qp, self._z_ws)
        return res.x, res.info.status, iters + res.info.iter

    def _solve(self, qp: object, z_ws: FloatArray) -> object:
        """Solve ``qp`` (already updated), warm started from ``z_ws`` unless this is the
        first solve after a reset; return its results.

        Primal warm start only: ProxSuite 0.8 (dense, box interface) given inequality duals,
        even zeros, failed with MAX_ITER / PRIMAL_INFEASIBLE on feasible rate-bounded QPs,
        and a zero-length dual vector segfaults it.
        """
        if self._use_ws:
            qp.solve(z_ws, None, None)  # type: ignore[attr-defined]
        else:
            qp.solve()  # type: ignore[attr-defined]
        return qp.results  # type: ignore[attr-defined]

    def _fallback(self) -> FloatArray:
        """After a failed solve: the next input of the previous plan (or hold u), in bounds."""
        z, nu, mnu = self._z, self._nu, self._mnu
        if self._k > 0 and self._m > 1:
            z[: mnu - nu] = z[nu:mnu]
        else:
            z[:mnu] = np.tile(self._u_prev / self._su, self._m)
        u = z[:nu] * self._su
        np.clip(u, self._u_prev + self._du_min, self._u_prev + self._du_max, out=u)
        np.clip(u, self._u_min, self._u_max, out=u)
        z[:nu] = u / self._su
        return u

    def last_qp(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Copies of the per-step QP data of the last step (for benchmarks and checks).

        Returns
        -------
        g : ndarray, shape (nz,)
            Linear term; the QP is ``min 1/2 z^T H z + g^T z`` with ``H = qp_data.H``.
        l, u : ndarray, shape (n_in,)
            Bounds of the general rows ``qp_data.G_in``; the box is ``qp_data.l_box``,
            ``qp_data.u_box``.
        """
        return self._g.copy(), self._lo.copy(), self._hi.copy()

    @property
    def last(self) -> MPCStep | None:
        """Record of the last step (built on access, with copies), or None after reset."""
        if self._k == 0:
            return None
        pb = self.problem
        U = (self._z[: self._mnu] * np.tile(self._su, pb.m)).reshape(pb.m, pb.nu)
        U[0] = self._u_prev  # the applied input (the solution clipped into the bounds)
        dU = np.diff(np.vstack([self._u_km1, U]), axis=0)
        pred = self.qp_data.pred
        Y = (pred.Phi @ self._w[: self._nx] + pred.Psi @ U.ravel()).reshape(pb.p, pb.ny)
        return MPCStep(
            u=frozen(self._u_prev.copy()),
            planned_inputs=frozen(U),
            planned_moves=frozen(dU),
            predicted_outputs=frozen(Y),
            x_hat=frozen(self._w[: self._nx].copy()),
            status=self._status.name,
            solved=self._solved,
            iterations=int(self._iter),
            solve_time_us=self._solve_us,
            step_time_us=self._step_us,
            relaxed=self._relaxed_used,
        )


def _check_estimator(est: object, nu: int, ny: int, Ts: float) -> Estimator:
    for attr in ("A", "B", "C", "reset", "correct", "predict"):
        if not hasattr(est, attr):
            raise MPCError(f"estimator: missing {attr!r} (see mpc.estimator.Estimator)")
    A = np.asarray(est.A)  # type: ignore[attr-defined]
    B = np.asarray(est.B)  # type: ignore[attr-defined]
    C = np.asarray(est.C)  # type: ignore[attr-defined]
    n = A.shape[0]
    if A.shape != (n, n) or B.shape != (n, nu) or C.shape != (ny, n):
        raise MPCError(
            f"estimator: prediction model shapes A {A.shape}, B {B.shape}, C {C.shape} do not "
            f"match the model's nu = {nu}, ny = {ny}"
        )
    est_Ts = getattr(est, "Ts", Ts)
    if abs(float(est_Ts) - Ts) > 1e-12 * Ts:
        raise MPCError(f"estimator: sample time {est_Ts} s differs from the model's {Ts} s")
    return est  # type: ignore[return-value]
