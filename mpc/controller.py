"""The linear MPC: the condensed QP over the m moves, solved once per step.

Built once (:func:`mpc.condensed.build_condensed_qp`, a :class:`~mpc.qp_solver.QPSolver`
workspace), then per step: check the measurement, estimate, form the QP's linear term and
row bounds, warm start from the previous plan shifted by one step, solve, clip the plan into
the bounds, apply its first input. Everything solver-specific is in :mod:`mpc.qp_solver`
and :mod:`mpc.proxsuite_adapter`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from math import isfinite
from time import perf_counter_ns
from typing import ClassVar, NoReturn

import numpy as np
from numpy.typing import ArrayLike

from mpc import defaults
from mpc.condensed import CondensedQP, build_condensed_qp
from mpc.errors import MPCError
from mpc.estimator import Estimator, KalmanEstimator, read_model
from mpc.problem import MPCProblem
from mpc.qp_solver import ProxQPSolver, QPSolver, QPWorkspace
from mpc.record import RecordField
from mpc.validation import FloatArray, as_vector, frozen

__all__ = ["LinearMPC", "MPCStep"]


@dataclass(frozen=True, eq=False)
class MPCStep:
    """Record of one controller step (copies; safe to keep).

    Attributes
    ----------
    u : ndarray, shape (nu,)
        Input applied at step k, V.
    planned_inputs : ndarray, shape (m, nu)
        The plan u(k..k+m-1), V, within the input (and rate) bounds like the applied input
        (after a failed solve: the fallback plan).
    planned_moves : ndarray, shape (m, nu)
        The moves du(k+j) = u(k+j) - u(k+j-1), V per sample.
    predicted_outputs : ndarray, shape (p, ny)
        Predicted outputs y(k+1..k+p) under the plan, V.
    x_hat : ndarray, shape (n_x,)
        Estimate x_hat(k|k) of the estimator's prediction-model state (x_hat(k|k-1) if the
        measurement was not used).
    status : str
        Solver status name, e.g. ``"PROXQP_SOLVED"``.
    solved : bool
        True if the QP was solved and its solution used; False: fallback applied.
    iterations : int
        Solver iterations (all sub-problems of the step together).
    solve_time_us : float
        Wall time of the QP solve, microseconds.
    step_time_us : float
        Wall time of the whole step (checks, estimator, QP data, solve), microseconds.
    relaxed : bool
        With general rows (rate or output bounds): True if the relaxed QP (input box only)
        already met every row, so no row entered a QP. False otherwise.
    qp_method : str
        How the QP was solved: ``"box"``, ``"relaxed"``, ``"working set"``, ``"full"``
        (see :mod:`mpc.qp_solver`), or ``""`` for a solver that does not say.
    measurement_used : bool
        False if y(k) was rejected (not finite, or beyond ``measurement_limit``): the
        estimate was then only predicted, not corrected, at this step.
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
    qp_method: str = ""
    measurement_used: bool = True


class LinearMPC:
    """Linear MPC with cost (35), hard input and rate bounds and soft output bounds.

    The controller knows nothing of the rig: bounds, scale factors and noise levels default
    to generic values (no bounds, unit scales, see :mod:`mpc.defaults`);
    :func:`studies.controllers.make_mpc` derives the paper rig's from a ``RigSpec``.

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
        target (nu,) V; see :class:`mpc.MPCProblem`.
    u_min, u_max : array_like, shape (nu,), optional
        Hard input bounds, V. Default none (-inf, +inf).
    du_min, du_max : array_like, shape (nu,), optional
        Hard rate bounds, V per sample. Default none.
    y_min, y_max : array_like, shape (ny,), optional
        Soft output bounds, V. Default none.
    input_scale, output_scale : array_like, optional
        Scale factors (nu,), (ny,), V. Default 1.
    soft_weight : float, optional
        Slack penalty of the soft output bounds (scaled units).
    terminal_weight : float, optional
        Factor on the infinite-horizon tail of the cost added at step p
        (:mod:`mpc.terminal`, docs/controller.md "Terminal cost"); default 0, the paper's
        cost (35), which stops at p.
    estimator : Estimator, optional
        State estimator (see :class:`mpc.estimator.Estimator`). Default
        ``KalmanEstimator(model, input_scale=..., output_scale=...)`` with this
        controller's scale factors.
    solver : QPSolver, optional
        Builds the QP workspace (default :class:`mpc.ProxQPSolver`, ProxSuite with the
        settings and reductions of :mod:`mpc.qp_solver`).
    measurement_limit : array_like, shape (ny,), optional
        Largest plausible |y_j|, V. A measurement with a non-finite entry or an entry
        beyond its limit is not used: the estimate is predicted, not corrected, for that
        step (``MPCStep.measurement_used`` is False). Default
        :data:`mpc.defaults.MEASUREMENT_LIMIT` output scales.
    reference_grid : sequence of (step, origin) or None, length ny, optional
        The levels an output is read on (a converter's), per output: its reference is
        tracked rounded to the nearest level ``origin + i step`` (V; ties up, as a
        mid-tread converter), since between two levels the measurement can never equal
        it and an integrating estimate would hunt (docs/controller.md, "The loop-aware
        design"). None (default) or a None entry: the reference as given.

    Raises
    ------
    MPCError
        Naming the argument, for any invalid argument (see :class:`mpc.MPCProblem`).
    """

    #: What the closed loop records of each step (:mod:`mpc.record`): attributes of
    #: :class:`MPCStep` and the names of their arrays in a trajectory's record.
    step_record: ClassVar[tuple[RecordField, ...]] = (
        RecordField("predicted_outputs", "predicted_outputs", float, ("p", "n_y"), "V"),
        RecordField("planned_inputs", "planned_inputs", float, ("m", "n_u"), "V"),
        RecordField("x_hat", "x_hat", float, ("n_x_hat",), "state units"),
        RecordField("iterations", "qp_iterations", int, (), "count"),
        RecordField("solve_time_us", "qp_solve_time_us", float, (), "us"),
        RecordField("step_time_us", "step_time_us", float, (), "us"),
        RecordField("solved", "qp_solved", bool, (), ""),
        RecordField("status", "qp_status", str, (), ""),
    )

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
        terminal_weight: float = 0.0,
        estimator: Estimator | None = None,
        solver: QPSolver | None = None,
        measurement_limit: ArrayLike | None = None,
        reference_grid: Sequence[tuple[float, float] | None] | None = None,
    ) -> None:
        _, B, C, Ts, _ = read_model(model)
        nu, ny = B.shape[1], C.shape[0]
        self.reference_grid = _reference_grid(reference_grid, ny)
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
            terminal_weight=terminal_weight,
        )
        pb = self.problem
        if estimator is None:
            estimator = KalmanEstimator(
                model, input_scale=pb.input_scale, output_scale=pb.output_scale
            )
        self.estimator = _check_estimator(estimator, nu, ny, Ts)
        if measurement_limit is None:
            limit = defaults.MEASUREMENT_LIMIT * pb.output_scale
        else:
            limit = as_vector("measurement_limit", measurement_limit, ny, positive=True)
        self.measurement_limit = frozen(np.array(limit))
        self.Ts = Ts
        self.qp_data: CondensedQP = build_condensed_qp(
            pb,
            self.estimator.A,
            self.estimator.B,
            self.estimator.C,
            getattr(self.estimator, "n_model_states", None),
        )
        if solver is None:
            solver = ProxQPSolver()
        if not hasattr(solver, "build"):
            raise MPCError(f"solver: expected a QPSolver with build(qp), got {solver!r}")
        self.solver = solver
        self._qp: QPWorkspace = solver.build(self.qp_data)

        q = self.qp_data
        self._nu, self._ny, self._p, self._m = nu, ny, pb.p, pb.m
        self._nx = self.estimator.A.shape[0]
        self._mnu = pb.m * nu
        self._nz = q.nz
        self._n_in = q.n_in
        self._lo = np.array(q.in_lo0)  # row bounds of the step (per-step parts added)
        self._hi = np.array(q.in_hi0)
        self._in_lo_w = frozen(np.hstack([q.in_lo_x, q.in_lo_u]))
        self._in_hi_w = frozen(np.hstack([q.in_hi_x, q.in_hi_u]))
        # hot-loop buffers
        self._g = np.array(q.g0)
        self._w = np.zeros(self._nx + nu + ny)  # [x_hat; u(k-1); r]
        self._wx = self._w[: self._nx + nu]
        self._has_g0 = bool(np.any(q.g0 != 0.0))
        self._z = np.zeros(q.nz)  # current plan (scaled)
        self._z_ws = np.zeros(q.nz)  # warm start
        self._su = frozen(np.array(pb.input_scale))
        self._su_m = frozen(np.tile(pb.input_scale, pb.m))
        self._u_min, self._u_max = pb.u_min, pb.u_max
        self._du_min, self._du_max = pb.du_min, pb.du_max
        self._u_prev = self._w[self._nx : self._nx + nu]  # u(k-1), a view into w
        self._u_km1 = np.zeros(nu)
        self._U = np.zeros((pb.m, nu))  # the plan in V
        self._G_w, self._G_R, self._g0 = q.G_w, q.G_R, q.g0
        self._G_xu = frozen(np.hstack([q.G_x, q.G_u]))
        self._rate = pb.has_rate_bounds
        self._bounds_list = tuple(a.tolist() for a in (pb.u_min, pb.u_max, pb.du_min, pb.du_max))
        self._status = "NOT_RUN"
        self._solved = False
        self._iter = 0
        self._method = ""
        self._used = True
        self._solve_us = 0.0
        self._step_us = 0.0
        self._k = 0
        self._grid = tuple(
            (j, step, origin)
            for j, level in enumerate(self.reference_grid)
            if level is not None
            for step, origin in (level,)
        )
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
        """Restart: estimator and solver reset, previous input ``u0`` (shape (nu,), V).

        ``u0`` defaults to 0 clipped into the input bounds.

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
        self._qp.reset()  # the first solve after a reset is cold
        self._U[:] = u
        self._z[: self._mnu] = self._U.ravel() / self._su_m
        self._z[self._mnu :] = 0.0
        self._z_ws[:] = self._z
        self._status = "NOT_RUN"
        self._solved = False
        self._iter = 0
        self._method = ""
        self._used = True
        self._solve_us = 0.0
        self._step_us = 0.0
        self._w[: self._nx] = 0.0
        self._k = 0

    def step(self, y_measured: ArrayLike, reference: ArrayLike) -> FloatArray:
        """One control step: estimate, solve the QP, return u(k).

        Parameters
        ----------
        y_measured : array_like, shape (ny,)
            Measured outputs y(k), V (for the paper's model [v_theta, v_oc]). A non-finite
            or implausible measurement (see ``measurement_limit``) is not used.
        reference : array_like, shape (ny,) or (p, ny)
            Constant set point, or a preview r(k+1), ..., r(k+p), V.

        Returns
        -------
        ndarray, shape (nu,)
            Input to apply over [k, k+1), V, always finite and within the bounds.

        Raises
        ------
        MPCError
            Naming ``y_measured`` for a wrong shape, ``reference`` for a wrong shape, NaN
            or inf.
        """
        t0 = perf_counter_ns()
        ny = self._ny
        try:
            y = np.asarray(y_measured, dtype=float)
            r = np.asarray(reference, dtype=float)
        except (TypeError, ValueError):  # a string, None, a ragged list (issue 22 item 14)
            _not_numbers(y_measured, reference)
        if y.shape != (ny,):
            raise MPCError(f"y_measured: expected shape ({ny},), got {y.shape}")
        if r.shape == (ny,):
            preview = False
        elif r.shape == (self._p, ny):
            preview = True
            r = r.ravel()
        else:
            raise MPCError(f"reference: expected shape ({ny},) or ({self._p}, {ny}), got {r.shape}")
        if not isfinite(r.dot(r)) and not np.isfinite(r).all():
            raise MPCError("reference: contains NaN or inf")
        if self._grid:
            r = self._on_grid(r)

        # estimate x_hat(k|k); w = [x_hat; u(k-1); r] (u(k-1) lives in w already).
        # A measurement that is not finite or beyond its limit is not used (predict only):
        # one product screens for both (NaN and inf fail the comparison).
        w = self._w
        nx, nu = self._nx, self._nu
        self._used = bool((np.abs(y) <= self.measurement_limit).all())
        w[:nx] = self.estimator.correct(y) if self._used else self.estimator.coast()
        g = self._g
        if preview:
            np.dot(self._G_xu, self._wx, out=g)
            g += self._G_R @ r
        else:
            w[nx + nu :] = r
            np.dot(self._G_w, w, out=g)
        if self._has_g0:
            g += self._g0
        if self._n_in:
            np.dot(self._in_lo_w, self._wx, out=self._lo)
            self._lo += self.qp_data.in_lo0
            np.dot(self._in_hi_w, self._wx, out=self._hi)
            self._hi += self.qp_data.in_hi0
        ts = perf_counter_ns()
        res = self._qp.solve(g, self._lo, self._hi, self._z_ws)
        te = perf_counter_ns()
        self._solve_us = (te - ts) * 1e-3
        self._status, self._iter = res.status, res.iterations
        self._method = getattr(res, "method", "")
        self._u_km1[:] = self._u_prev
        x = res.x
        if res.solved and isfinite(x.dot(x)):
            self._z[:] = x
            self._set_plan_from_z()
            self._solved = True
        else:
            self._fallback()
            self._solved = False
        u = self._U[0].copy()
        self.estimator.predict(u)
        self._u_prev[:] = u
        # warm start for the next step: the plan shifted by one step, last input held
        mnu = self._mnu
        z, zw = self._z, self._z_ws
        zw[: mnu - nu] = z[nu:mnu]
        zw[mnu - nu : mnu] = z[mnu - nu : mnu]
        zw[mnu:] = z[mnu:]
        self._k += 1
        self._step_us = (perf_counter_ns() - t0) * 1e-3
        return u

    def _on_grid(self, r: FloatArray) -> FloatArray:
        """The reference (shape (ny,) or its preview raveled) on the outputs' levels."""
        r = r.reshape(-1, self._ny).copy()
        for j, step, origin in self._grid:
            r[:, j] = origin + step * np.floor((r[:, j] - origin) / step + 0.5)
        return r.ravel()

    def _set_plan_from_z(self) -> None:
        """The plan in V from the scaled solution, clipped into the bounds move by move.

        The solver meets the bounds to its tolerance only (up to 4e-7 V outside measured);
        clipping u(k+j) into the rate bounds around u(k+j-1) and then into the input box
        keeps both (the box cannot undo the rate bound: u(k+j-1) is inside the box and
        du_min <= 0 <= du_max).
        """
        U = self._U
        np.multiply(self._z[: self._mnu], self._su_m, out=U.ravel())
        if self._rate:  # sequential; in Python floats (m nu numbers: cheaper than numpy calls)
            rows = U.tolist()
            prev = self._u_km1.tolist()
            lo_u, hi_u, lo_d, hi_d = self._bounds_list
            for row in rows:
                for i, v in enumerate(row):
                    v = min(max(v, prev[i] + lo_d[i]), prev[i] + hi_d[i])
                    row[i] = min(max(v, lo_u[i]), hi_u[i])
                prev = row
            U[:] = rows
        else:  # the ufuncs directly: np.clip's Python wrapper costs more than the clipping
            np.minimum(U, self._u_max, out=U)
            np.maximum(U, self._u_min, out=U)
        np.divide(U.ravel(), self._su_m, out=self._z[: self._mnu])

    def _fallback(self) -> None:
        """After a failed solve: the next input of the previous plan (or hold u), in bounds."""
        U, m = self._U, self._m
        if self._k > 0 and m > 1:
            U[:-1] = U[1:].copy()
        else:
            U[:] = self._u_prev
        self._z[: self._mnu] = U.ravel() / self._su_m
        self._z[self._mnu :] = 0.0
        self._set_plan_from_z()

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
    def last_solution(self) -> FloatArray:
        """Copy of the last step's scaled plan ``[U; eps]``, shape (nz,) (for benchmarks)."""
        return self._z.copy()

    @property
    def last(self) -> MPCStep | None:
        """Record of the last step (built on access, with copies), or None after reset."""
        if self._k == 0:
            return None
        pb = self.problem
        U = self._U.copy()
        dU = np.diff(np.vstack([self._u_km1, U]), axis=0)
        pred = self.qp_data.pred
        Y = (pred.Phi @ self._w[: self._nx] + pred.Psi @ U.ravel()).reshape(pb.p, pb.ny)
        return MPCStep(
            u=frozen(self._u_prev.copy()),
            planned_inputs=frozen(U),
            planned_moves=frozen(dU),
            predicted_outputs=frozen(Y),
            x_hat=frozen(self._w[: self._nx].copy()),
            status=str(self._status),
            solved=self._solved,
            iterations=int(self._iter),
            solve_time_us=self._solve_us,
            step_time_us=self._step_us,
            relaxed=self._method == "relaxed",
            qp_method=str(self._method),
            measurement_used=self._used,
        )


def _not_numbers(y_measured: object, reference: object) -> NoReturn:
    """The MPCError of a step whose measurement or reference is not numbers, naming it."""
    for name, value in (("y_measured", y_measured), ("reference", reference)):
        try:
            np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise MPCError(f"{name}: expected numbers in V, got {value!r}") from None
    raise AssertionError("unreachable: one of them is not numbers")  # pragma: no cover


def _reference_grid(
    value: Sequence[tuple[float, float] | None] | None, ny: int
) -> tuple[tuple[float, float] | None, ...]:
    """``reference_grid`` checked: ny entries, each None or (step > 0, origin) finite, V."""
    if value is None:
        return (None,) * ny
    bad = MPCError(
        f"reference_grid: expected {ny} entries, each None or (step > 0, origin) in V, "
        f"got {value!r}"
    )
    if isinstance(value, str | bytes) or not isinstance(value, Sequence) or len(value) != ny:
        raise bad
    out: list[tuple[float, float] | None] = []
    for level in value:
        if level is None:
            out.append(None)
            continue
        try:
            step, origin = (float(v) for v in level)
        except (TypeError, ValueError):
            raise bad from None
        if not (isfinite(step) and step > 0.0 and isfinite(origin)):
            raise bad
        out.append((step, origin))
    return tuple(out)


def _check_estimator(est: object, nu: int, ny: int, Ts: float) -> Estimator:
    for attr in ("A", "B", "C", "reset", "correct", "coast", "predict"):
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
