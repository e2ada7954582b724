"""Solving the MPC's condensed QP exactly and fast: the solver protocol and its ProxSuite solver.

:class:`mpc.LinearMPC` builds one :class:`QPWorkspace` from its :class:`~mpc.CondensedQP`
through a :class:`QPSolver` (default :class:`ProxQPSolver`) and calls
``workspace.solve(g, lo, hi, x_warm)`` once per step. Tests inject a failing solver the
same way (``LinearMPC(model, solver=...)``).

The QP is ``min 1/2 z^T H z + g^T z`` over ``z = [U; eps]`` (the scaled inputs and, with
soft output bounds, one slack), with the input box and ``n_in`` general rows
``lo <= G z <= hi`` (rate rows, soft output rows). :class:`ProxQPSolver` solves it with
three exact reductions before it gives ProxSuite the whole problem (``docs/controller.md``,
"Why soft output bounds were slow"):

0. **The previous active set.** If rows were active at the previous step, the KKT system
   of that active set (with this step's data) is solved first; if its solution is primal
   and dual feasible it is the optimum, exactly, and no QP is solved ("active set"). Near
   a steady state, where the active set does not change, this is most steps.
1. **Relaxed QP** (input box only). If its solution meets every row (to ``10 eps_abs``), it
   is the optimum: the full QP only adds constraints, and a zero slack costs nothing.
2. **Working set of rows** (hard, slack 0). Otherwise a QP with the box and at most
   ``m nu`` of the rows: those active at the previous step (and the same constraints one
   sample later in the horizon), then the most violated ones, added until the solution
   meets every row; with no previous active set and no more than ``m nu`` rows in all
   (rate bounds alone), all of them at once. A relaxation whose solution is feasible is
   the optimum, so this is exact; at most ``m nu`` rows can be independent and active at
   once. It matters because ProxSuite's cost per iteration grows with the number of rows
   (its line search evaluates its merit function at every breakpoint), while one or two of
   the 70 output rows bind. The multipliers of the previous step warm-start the duals.
3. **Exact penalty, tested instead of solved.** The soft bounds' penalty
   ``soft_weight (eps^2 + eps)`` is exact: with the bounds met, ``eps = 0`` is optimal
   exactly when the output rows' multipliers sum to at most ``soft_weight / 2`` (the
   KKT condition of ``eps >= 0``). So the slack enters a QP only if the hard problem is
   infeasible or that sum is exceeded. Solved with the slack, that bound's multiplier
   is ``soft_weight / 2 = 5e4`` whenever the bounds can be met: ProxSuite, started with
   zero duals at every solve, had to grow it from 0, and that was most of the hundreds
   of iterations. Where the slack is needed it is scaled by ``soft_weight`` (its
   multiplier becomes 1/2).

Otherwise (or with ``working_set=False``) ProxSuite solves the full QP, warm-started with
the shifted plan and the last multipliers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal, Protocol, runtime_checkable

import numpy as np

from mpc.condensed import CondensedQP
from mpc.proxsuite_adapter import ProxQPSettings, ProxQPWorkspace
from mpc.validation import FloatArray

__all__ = ["ProxQPSolver", "QPResult", "QPSolver", "QPWorkspace"]


@dataclass(eq=False)
class QPResult:
    """Result of one solve (one object per workspace, overwritten by every solve).

    Attributes
    ----------
    x : ndarray, shape (nz,)
        The solution ``[U; eps]`` (scaled inputs, slack in scaled output units).
    solved : bool
        True if the QP was solved and ``x`` is its optimum (to the solver's tolerance).
    status : str
        Solver status, e.g. ``"PROXQP_SOLVED"``, ``"PROXQP_MAX_ITER_REACHED"``.
    iterations : int
        Solver iterations over all the sub-problems of this solve.
    method : str
        ``"box"`` (no rows: the unconstrained optimum ``-H^-1 g`` when it meets the box,
        exactly and with 0 iterations, else ProxSuite's box QP), ``"relaxed"``,
        ``"active set"`` (the previous step's active set was optimal again, checked by one
        KKT solve), ``"working set"`` or ``"full"``.
    rows : int
        General rows in the last sub-problem solved (0 for the box and relaxed QPs).
    """

    x: FloatArray
    solved: bool = False
    status: str = "NOT_RUN"
    iterations: int = 0
    method: str = ""
    rows: int = 0


@runtime_checkable
class QPWorkspace(Protocol):
    """A QP solver built for one condensed QP (see the module docstring)."""

    def reset(self) -> None:
        """Forget every warm start; the next solve is cold."""

    def solve(self, g: FloatArray, lo: FloatArray, hi: FloatArray, x_warm: FloatArray) -> QPResult:
        """Solve with linear term ``g`` (nz,), row bounds ``lo``, ``hi`` (n_in,) and the
        primal warm start ``x_warm`` (nz,); return the (reused) result record."""


@runtime_checkable
class QPSolver(Protocol):
    """Builds a :class:`QPWorkspace` for a condensed QP."""

    def build(self, qp: CondensedQP) -> QPWorkspace:
        """Allocate everything the solves of ``qp`` need."""


@dataclass(frozen=True)
class ProxQPSolver:
    """The default solver: ProxSuite's dense solver with the reductions of this module.

    Attributes
    ----------
    settings : ProxQPSettings
        Tolerances, iteration limit, initial guess (see :class:`ProxQPSettings`).
    working_set : bool
        Use the relaxed QP and the working set of rows (default True); False gives
        ProxSuite the full QP at every step (for comparison).
    hard_max_iter : int
        Iteration budget of the hard (slack-free) working-set QP when there are output
        rows: that QP can be infeasible, and ProxSuite runs to its limit then; the full,
        always feasible QP follows.
    """

    settings: ProxQPSettings = field(default_factory=ProxQPSettings)
    working_set: bool = True
    hard_max_iter: int = 100

    @classmethod
    def with_settings(
        cls,
        *,
        eps_abs: float = 1.0e-9,
        eps_rel: float = 0.0,
        max_iter: int = 1000,
        initial_guess: Literal["shifted", "equality", "cold"] = "shifted",
        working_set: bool = True,
    ) -> ProxQPSolver:
        """Shorthand: ``ProxQPSolver.with_settings(eps_abs=1e-12)``."""
        return cls(ProxQPSettings(eps_abs, eps_rel, max_iter, initial_guess), working_set)

    def build(self, qp: CondensedQP) -> QPWorkspace:
        """A :class:`QPWorkspace` for ``qp``."""
        return _ProxQPMPC(qp, self)


class _ProxQPMPC:
    """The workspaces and the bookkeeping of :class:`ProxQPSolver` for one condensed QP."""

    #: Linear KKT systems the polishing step may solve per QP.
    _POLISH_STEPS = 6

    def __init__(self, qp: CondensedQP, solver: ProxQPSolver) -> None:
        st = solver.settings
        pb = qp.problem
        self._nU = nU = pb.m * pb.nu
        self._nu = pb.nu
        self._nz = nz = qp.nz
        self._n_rows = n_rows = qp.n_in
        self._slack = qp.n_slack == 1
        self._tol = 10.0 * st.eps_abs  # a row met to this (scaled units) counts as met
        self._warm = st.initial_guess == "shifted"  # warm starts, the active set's included
        self.result = QPResult(x=np.zeros(nz))
        HU = np.ascontiguousarray(qp.H[:nU, :nU])
        lbU, ubU = np.array(qp.l_box[:nU]), np.array(qp.u_box[:nU])
        self._box = ProxQPWorkspace(HU, lbU, ubU, 0, st)
        self._HU, self._lbU, self._ubU = HU, lbU, ubU
        self._eyeU = np.eye(nU)
        self._HUinv = np.linalg.inv(HU)  # H is constant and positive definite (checked)
        self._x0 = np.zeros(nU)  # the unconstrained optimum of the box-only step
        self._zb = np.zeros(nU)  # box duals of the box-only QP, shifted (its dual warm start)
        self._ws = solver.working_set and n_rows > 0
        if n_rows == 0:
            return
        self._GU = np.ascontiguousarray(qp.G_in[:, :nU])
        self._GUHinv = self._GU @ self._HUinv  # G H^-1, and G H^-1 G^T: the polish's
        self._gram = self._GUHinv @ self._GU.T  # Schur complements, built once
        self._prev = np.asarray(qp.row_prev)
        self._soft = np.asarray(qp.row_soft)
        self._lam = np.zeros(n_rows)  # last multipliers, by row
        self._carry = np.zeros(0, dtype=int)  # rows to start the next working set with
        self._r = np.zeros(n_rows)
        self._viol = np.zeros(n_rows)
        self._zbox = np.zeros(nU)  # last box duals of the hard QP
        if self._ws:
            K = self._K = min(n_rows, nU)
            self._hard = ProxQPWorkspace(
                HU,
                lbU,
                ubU,
                K,
                st,
                max_iter=(min(st.max_iter, solver.hard_max_iter) if self._soft.any() else None),
                preconditioner=False,  # its rows change at every solve (adapter item 9)
            )
            self._CW = np.zeros((K, nU))
            self._lW = np.full(K, -np.inf)
            self._uW = np.full(K, np.inf)
            self._zW = np.zeros(K + nU)
            self._xw = np.zeros(nU)
        # the full QP, slack scaled by soft_weight (its bound's multiplier becomes 1/2)
        self._sigma = pb.soft_weight if self._slack else 1.0
        Hs = np.array(qp.H)
        Gs = np.array(qp.G_in)
        if self._slack:
            Hs[-1, -1] /= self._sigma**2
            Gs[:, -1] /= self._sigma
            self._g_eps = float(qp.g0[-1])  # soft_weight / 2: the exact-penalty threshold
        self._full = ProxQPWorkspace(Hs, np.array(qp.l_box), np.array(qp.u_box), n_rows, st, C=Gs)
        self._gs = np.zeros(nz)
        self._xs = np.zeros(nz)
        self._zs = np.zeros(n_rows + nz)

    def reset(self) -> None:
        self._box.reset()
        self._zb[:] = 0.0
        if self._n_rows:
            self._full.reset()
            self._lam[:] = 0.0
            self._zbox[:] = 0.0
            self._carry = np.zeros(0, dtype=int)
            if self._ws:
                self._hard.reset()

    # ------------------------------------------------------------------ solve
    def solve(self, g: FloatArray, lo: FloatArray, hi: FloatArray, x_warm: FloatArray) -> QPResult:
        res = self.result
        nU = self._nU
        if self._n_rows == 0:
            ok = self._solve_box(g, x_warm)
            res.x[:] = self._box.x
            res.solved, res.status, res.iterations = ok, self._box.status, self._box.iterations
            res.method, res.rows = "box", 0
            return res
        iters = 0
        if self._ws:
            done, iters = self._working_set(g[:nU], lo, hi, x_warm[:nU])
            if done:
                return res
        self._solve_full(g, lo, hi, x_warm, iters)
        return res

    def _solve_box(self, g: FloatArray, x_warm: FloatArray) -> bool:
        """The box-only QP, warm-started with the shifted plan (primal only: the shifted box
        duals of a previous step, when the active set had changed, left costs 2.5e-6 off the
        optimum on random QPs; with ``warm_mu_in`` a bound that stays active stays exactly
        active, first-move error 1e-9 instead of up to 7e-7 of the range)."""
        box = self._box
        # The unconstrained optimum -H^-1 g, if it meets the box, is the optimum (convex QP),
        # exactly: no iterations, and no solver tolerance (through a cond(H) of 2.6e4,
        # eps_abs 1e-13 had left 1.1e-9 V in u; docs/controller.md).
        x0 = self._x0
        np.dot(self._HUinv, g, out=x0)
        x0 *= -1.0
        if (x0 >= self._lbU).all() and (x0 <= self._ubU).all():
            box.x[:] = x0
            box.z[:] = 0.0
            box.iterations, box.status = 0, "PROXQP_SOLVED"
            self._zb[:] = 0.0
            return True
        ok = box.solve(g, x_warm)
        nu, zb, z = self._nu, self._zb, box.z
        if ok:
            zb[:-nu] = z[nu:]
            zb[-nu:] = z[-nu:]
        else:
            zb[:] = 0.0
        return ok

    def _violation(self, x: FloatArray, lo: FloatArray, hi: FloatArray) -> FloatArray:
        """max(lo - G x, G x - hi) per row (scaled units; <= 0 where met)."""
        r, v = self._r, self._viol
        np.dot(self._GU, x, out=r)
        np.subtract(lo, r, out=v)
        r -= hi
        np.maximum(v, r, out=v)
        return v

    def _working_set(
        self, gU: FloatArray, lo: FloatArray, hi: FloatArray, xwU: FloatArray
    ) -> tuple[bool, int]:
        """Steps 1 and 2 of the module docstring; True if they found the optimum."""
        res = self.result
        nU, K, tol = self._nU, self._K, self._tol
        W = self._carry
        iters = 0
        if W.size and self._warm:
            # the previous step's active set, tried first by one KKT solve: if it is primal
            # and dual feasible for this step's data it is the optimum (ProxSuite not needed)
            lam0, zb0 = self._lam[W], self._zbox.copy()
            if self._polish(gU, lo, hi, W, lam0, zb0):
                active, mult = self._polished
                if not (self._slack and np.abs(mult[self._soft[active]]).sum() > self._g_eps):
                    self._lam[:] = 0.0
                    self._lam[active] = mult
                    self._shift_box_duals(zb0)
                    self._finish("active set", active.size, 0, active[mult != 0.0])
                    return True, 0
        if W.size == 0:
            box = self._box
            ok = self._solve_box(gU, xwU)
            iters += box.iterations
            if not ok:
                return False, iters
            viol = self._violation(box.x, lo, hi)
            bad = np.flatnonzero(viol > tol)
            if bad.size == 0:  # the relaxed optimum meets every row: it is the optimum
                res.x[:nU] = box.x
                res.x[nU:] = 0.0
                self._lam[:] = 0.0
                self._finish("relaxed", 0, iters)
                return True, iters
            if self._n_rows <= K:
                # every row fits in the working set: the hard QP itself, in one solve (from
                # rest with rate bounds, 18 ProxSuite iterations instead of 42 in 3 rounds)
                W = np.arange(self._n_rows)
            else:
                W = bad[np.argsort(-viol[bad], kind="stable")[:K]]
            xw = box.x
        else:
            xw = xwU
        hard = self._hard
        CW, lW, uW, zW = self._CW, self._lW, self._uW, self._zW
        for _ in range(K):
            n = W.size
            CW[:n] = self._GU[W]
            CW[n:] = 0.0
            lW[:n] = lo[W]
            uW[:n] = hi[W]
            lW[n:] = -np.inf
            uW[n:] = np.inf
            zW[:n] = self._lam[W]
            zW[n:K] = 0.0
            zW[K:] = self._zbox
            ok = hard.solve(gU, xw, zW, C=CW, lo=lW, hi=uW)
            iters += hard.iterations
            if not ok:
                return False, iters
            x = hard.x
            lam = hard.z[:n]
            viol = self._violation(x, lo, hi)
            viol[W] = -np.inf  # rows of the working set are the QP's to meet
            bad = np.flatnonzero(viol > tol)
            if bad.size == 0:
                lam = np.array(lam)
                zbox = np.array(hard.z[K:])
                res.x[:nU] = x
                res.x[nU:] = 0.0
                if self._polish(gU, lo, hi, W, lam, zbox):
                    active, mult = self._polished
                else:
                    active, mult = W, lam
                if self._slack and np.abs(mult[self._soft[active]]).sum() > self._g_eps:
                    return False, iters  # eps = 0 is not optimal: the slack QP decides
                self._lam[:] = 0.0
                self._lam[active] = mult
                self._shift_box_duals(zbox)
                self._finish("working set", n, iters, active[mult != 0.0])
                return True, iters
            room = K - n
            if room == 0:
                return False, iters
            self._lam[W] = lam  # warm start of the next round
            W = np.concatenate([W, bad[np.argsort(-viol[bad], kind="stable")[:room]]])
            xw = self._xw
            xw[:] = x  # a copy: the update before the next solve clears hard.x
        return False, iters

    def _polish(
        self,
        gU: FloatArray,
        lo: FloatArray,
        hi: FloatArray,
        W: np.ndarray,
        lam: FloatArray,
        zbox: FloatArray,
    ) -> bool:
        """Replace the working-set solution by the exact one on its active set, if valid.

        The idea of OSQP's solution polishing (Stellato et al. 2020): ProxSuite's augmented
        Lagrangian meets complementarity only to its proximal parameter, which on the
        near-degenerate output rows of a soft bound at the set point left first moves up to
        4e-6 of the range off the exact optimum. Starting from the active set it found (rows
        and box bounds whose multiplier is above 1e-7 of the largest), the optimum solves one
        linear KKT system; a few active-set corrections follow (a constraint whose
        multiplier has the wrong sign leaves, the most violated row or bound joins) until
        the KKT point is primal and dual feasible to round-off, at most ``_POLISH_STEPS``
        systems. On success ``res.x`` and ``zbox`` are overwritten and ``self._polished``
        holds the active rows and their multipliers.
        """
        single = self._polish_single(gU, lo, hi, W, lam, zbox)
        if single is not None:
            return single
        nU = self._nU
        big = max(float(np.abs(lam).max(initial=0.0)), float(np.abs(zbox).max(initial=0.0)))
        if big == 0.0:
            return False
        eps = 1e-11  # primal feasibility to round-off (scaled units, O(1) data)
        dual_tol = 1e-11 * max(1.0, big)
        bound = np.where(lam > 0.0, hi[W], lo[W])
        act = (np.abs(lam) > 1e-7 * big) & np.isfinite(bound)
        rows, sr, br = W[act], np.sign(lam[act]), bound[act]
        fx = np.flatnonzero(np.abs(zbox) > 1e-7 * big)
        sf = np.sign(zbox[fx])
        bf = np.where(sf > 0.0, self._ubU[fx], self._lbU[fx])
        # Schur complement with the constant H^-1: constraints A x = b (rows of G, unit rows
        # for the fixed inputs), x = x0 - H^-1 A^T mult, (A H^-1 A^T) mult = A x0 - b
        Hi, GH = self._HUinv, self._GUHinv
        x0 = -(Hi @ gU)
        for _ in range(self._POLISH_STEPS):
            nr, nf = rows.size, fx.size
            if nr + nf == 0:
                mult, x = np.zeros(0), x0
            elif nr == 1 and nf == 0:  # the common case: one row, by scalars
                r0 = rows[0]
                s0 = self._gram[r0, r0]
                if s0 <= 0.0:
                    return False
                m0 = (float(self._GU[r0] @ x0) - br[0]) / s0
                mult = np.array([m0])
                x = x0 - m0 * GH[r0]
            else:
                M = np.concatenate([GH[rows], Hi[fx]]) if nf else GH[rows]  # A H^-1
                if nf:
                    A = np.concatenate([self._GU[rows], self._eyeU[fx]])
                    S = M @ A.T
                    r = A @ x0 - np.concatenate([br, bf])
                else:
                    S = self._gram[np.ix_(rows, rows)]
                    r = self._GU[rows] @ x0 - br
                if nr + nf == 1:
                    if S[0, 0] <= 0.0:
                        return False
                    mult = r / S[0, 0]
                else:
                    try:
                        mult = np.linalg.solve(S, r)
                    except np.linalg.LinAlgError:
                        return False
                x = x0 - M.T @ mult  # H x + g + A^T mult = 0 and A x = b
            signed = mult * (np.concatenate([sr, sf]) if nf else sr)
            if signed.size and signed.min() < -dual_tol:  # a wrong-signed multiplier leaves
                i = int(np.argmin(signed))
                if i < nr:
                    rows, sr, br = np.delete(rows, i), np.delete(sr, i), np.delete(br, i)
                else:
                    i -= nr
                    fx, sf, bf = np.delete(fx, i), np.delete(sf, i), np.delete(bf, i)
                continue
            below, above = self._lbU - x, x - self._ubU
            vb = np.maximum(below, above)
            vr = self._violation(x, lo, hi)
            ib, ir = int(vb.argmax()), int(vr.argmax())
            if vb[ib] <= eps and vr[ir] <= eps:
                self.result.x[:nU] = x
                self._polished = (rows, mult[:nr])
                zbox[:] = 0.0
                zbox[fx] = mult[nr:]
                return True
            if vb[ib] >= vr[ir]:  # the most violated bound or row joins
                up = above[ib] > below[ib]
                fx, sf = np.append(fx, ib), np.append(sf, 1.0 if up else -1.0)
                bf = np.append(bf, self._ubU[ib] if up else self._lbU[ib])
            else:
                up = float(self._GU[ir] @ x) > hi[ir]
                rows, sr = np.append(rows, ir), np.append(sr, 1.0 if up else -1.0)
                br = np.append(br, hi[ir] if up else lo[ir])
        return False

    def _polish_single(
        self,
        gU: FloatArray,
        lo: FloatArray,
        hi: FloatArray,
        W: np.ndarray,
        lam: FloatArray,
        zbox: FloatArray,
    ) -> bool | None:
        """The common case of :meth:`_polish` with fewer numpy calls: one active row and no
        input at a bound (on the soft-bound benchmark 568 of 600 steps). The same operations
        in the same order as the general path's first KKT solve, so the result is the same
        to the bit; None when the case is not this one or its solution is not accepted at
        once (the general path then decides, from the start)."""
        lam_l = lam.tolist()
        big = max((abs(v) for v in lam_l), default=0.0)
        zmax = float(np.abs(zbox).max(initial=0.0))
        big = max(big, zmax)
        if big == 0.0:
            return False
        thr = 1e-7 * big
        if zmax > thr:
            return None
        active = [i for i, v in enumerate(lam_l) if abs(v) > thr]
        if len(active) != 1:
            return None
        i0 = active[0]
        r0, l0 = int(W[i0]), lam_l[i0]
        b0 = float(hi[r0] if l0 > 0.0 else lo[r0])
        s0 = float(self._gram[r0, r0])
        if not math.isfinite(b0) or s0 <= 0.0:
            return None
        x0 = -(self._HUinv @ gU)
        m0 = (float(self._GU[r0] @ x0) - b0) / s0
        if m0 * math.copysign(1.0, l0) < -1e-11 * max(1.0, big):
            return None
        x = x0 - m0 * self._GUHinv[r0]
        eps = 1e-11
        if float(np.maximum(self._lbU - x, x - self._ubU).max()) > eps:
            return None
        if float(self._violation(x, lo, hi).max()) > eps:
            return None
        self.result.x[: self._nU] = x
        self._polished = (W[i0 : i0 + 1], np.array([m0]))
        zbox[:] = 0.0
        return True

    def _solve_full(
        self, g: FloatArray, lo: FloatArray, hi: FloatArray, x_warm: FloatArray, iters: int
    ) -> None:
        """ProxSuite on the whole QP (slack scaled by sigma), warm-started."""
        res, full, nU, n_rows = self.result, self._full, self._nU, self._n_rows
        gs, xs, zs = self._gs, self._xs, self._zs
        gs[:] = g
        xs[:] = x_warm
        if self._slack:
            gs[-1] /= self._sigma
            xs[-1] *= self._sigma
        zs[:n_rows] = self._lam
        zs[n_rows:] = 0.0
        ok = full.solve(gs, xs, zs, lo=lo, hi=hi)
        iters += full.iterations
        res.x[:] = full.x
        if self._slack:
            res.x[-1] /= self._sigma
        res.solved, res.status = ok, full.status
        res.iterations, res.method, res.rows = iters, "full", n_rows
        if ok:
            self._lam[:] = full.z[:n_rows]
            self._shift_box_duals(full.z[n_rows : n_rows + nU])
            self._carry = self._next_rows(np.flatnonzero(self._lam))
        else:
            self._lam[:] = 0.0
            self._zb[:] = 0.0
            self._carry = np.zeros(0, dtype=int)

    def _finish(self, method: str, rows: int, iters: int, active: np.ndarray | None = None) -> None:
        res = self.result
        res.solved, res.status, res.iterations = True, "PROXQP_SOLVED", iters
        res.method, res.rows = method, rows
        self._carry = (
            np.zeros(0, dtype=int)
            if active is None or active.size == 0
            else self._next_rows(active)
        )

    def _next_rows(self, active: np.ndarray) -> np.ndarray:
        """The working set to start the next step with: the active rows and, one sample
        later, the same constraints (``row_prev``); at most K, largest multipliers first."""
        if active.size == 0:
            return active
        prev = self._prev[active]
        rows = np.array(sorted(set(active.tolist()) | {p for p in prev.tolist() if p >= 0}))
        if self._ws and rows.size > self._K:
            rows = rows[np.argsort(-np.abs(self._lam[rows]), kind="stable")[: self._K]]
        return rows

    def _shift_box_duals(self, zbox: FloatArray) -> None:
        """Keep the input-box duals, shifted one move like the plan, for the next warm start
        of the working-set QP and of the box-only QP (which would otherwise start from the
        duals of the last step it solved, possibly many steps ago)."""
        nu, zb = self._nu, self._zbox
        zb[:-nu] = zbox[nu:]
        zb[-nu:] = zbox[-nu:]
        self._zb[:] = zb
