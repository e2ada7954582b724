"""The one place that talks to ProxSuite: its build, its settings and every workaround.

:class:`ProxQPWorkspace` wraps one ``proxsuite.proxqp.dense.QP`` with the box interface and a
fixed number of general rows. Everything ProxSuite-specific lives here, each item with its
cause (found on ProxSuite 0.8.0, dense backend, box interface; the references are tests or
the benchmark ``benchmarks/bench_mpc.py``):

1. **Build.** ProxSuite ships three builds of the same solver (SSE2 baseline, AVX2,
   AVX-512) and picks the widest the CPU has. The AVX2 and AVX-512 builds are not bitwise
   reproducible: the same QP in two workspaces gives solutions up to 1e-16 apart, and the
   closed loop amplifies that to 1e-11 V in the inputs and 1e-8 relative in study metrics.
   Cause: ProxSuite's workspace buffers come from ``malloc`` (16-byte aligned) while its
   SIMD kernels split reductions at 32- or 64-byte boundaries, so the summation order, and
   the rounding, depend on where ``malloc`` put each buffer. Shown by forcing every
   allocation to 64-byte alignment (an ``LD_PRELOAD`` shim): the AVX builds then become
   bitwise reproducible. The SSE2 build works in 16-byte packets, which ``malloc`` always
   aligns, so it is reproducible, at about 1.3x the solve time on the paper's box-only QP.
   This module therefore makes ProxSuite load its SSE2 build, unless the environment
   variable ``FLEXLINK_PROXSUITE_BUILD=native`` asks for ProxSuite's own choice, or
   ProxSuite was imported before :mod:`mpc` (then its build is kept, and
   :data:`PROXSUITE_BUILD` says which; ``tests/test_mpc_determinism.py``).
2. **Update before every solve.** ``solve()`` twice without an ``update`` in between returned
   ``MAX_ITER_REACHED``; every :meth:`ProxQPWorkspace.solve` updates first.
3. **Warm start written in place.** ``QP.solve(x, y, z)`` replaces ``results.z`` (box duals
   included, length ``n_in + n``) by the given ``z`` of length ``n_in``: the box duals are
   dropped and the solver then reads past the end of the shorter vector (solves that never
   converge, 2.6 s at the iteration limit; with ``n_in = 0`` a segfault). This is what earlier
   looked like "ProxSuite fails when given inequality duals". ``results.x`` and
   ``results.z`` are writable views of ProxSuite's own vectors, so the warm start (primal,
   row duals and box duals) is written into them after the ``update`` and ``solve()`` is
   called without arguments.
4. **The first solve of a workspace is cold.** A warm start given before the workspace's
   first solve ran into the iteration limit on a rate-bounded QP.
5. **No infeasibility certificate** (``eps_primal_inf = 0``). With the default 1e-4 ProxSuite
   declared feasible warm-started rate- and soft-bounded QPs infeasible; the MPC's QPs are
   feasible by construction (the hard-bounded sub-problems of :mod:`mpc.qp_solver` are
   given an iteration budget instead).
6. **Proximal parameter of warm-started solves.** Every ``WARM_START`` solve restarts the
   augmented-Lagrangian penalty at ``default_mu_in`` (0.1), which throws away a good warm
   start: ProxSuite first loosens the constraints, then tightens them again over tens of
   iterations, and with 0.1 it stops with a bound that should be active up to 7e-7 of
   the input range inside it. Warm-started solves use ``warm_mu_in`` (default 1e-4; the
   first solve of a workspace keeps 0.1). Not 1e-5 or below: there ProxSuite's "cold
   restart" (no progress while ``mu_in <= 1e-5``) resets it to 0.91 (measured: p99
   iterations 13 at 1e-4, 285 at 1e-5).
7. ``WARM_START_WITH_PREVIOUS_RESULT`` with the box interface crashed the process: not used.
8. Zero-length arrays (no rows) are passed as ``None``.
9. **No equilibration where the rows change.** ProxSuite computes its Ruiz equilibration
   at ``init`` and keeps it through ``update`` (recomputing it costs a factorisation), and
   tests convergence in the equilibrated units; with other rows than those it was computed
   for, solves stopped early (see ``preconditioner``).
"""

from __future__ import annotations

import os
import sys
import types
from dataclasses import dataclass
from typing import Literal

import numpy as np

from mpc.errors import MPCError
from mpc.validation import FloatArray, as_nonnegative_float, as_positive_int, is_real

__all__ = ["PROXSUITE_BUILD", "ProxQPSettings", "ProxQPWorkspace"]

#: Environment variable that lets ProxSuite pick its own (faster, not bitwise
#: reproducible) build: ``FLEXLINK_PROXSUITE_BUILD=native``. Default: the SSE2 build.
BUILD_VARIABLE = "FLEXLINK_PROXSUITE_BUILD"


def _load_proxqp() -> tuple[types.ModuleType, str]:
    """Import ProxSuite, making it load its SSE2 build (item 1 of the module docstring)."""
    choice = os.environ.get(BUILD_VARIABLE, "sse2").strip().lower()
    if choice not in ("sse2", "native"):
        raise MPCError(f"{BUILD_VARIABLE}: expected 'sse2' or 'native', got {choice!r}")
    if choice == "sse2" and "proxsuite" not in sys.modules:
        # ProxSuite's package __init__ asks proxsuite.instructionset which build to load;
        # answering "no AVX" makes it load proxsuite_pywrap, the SSE2 baseline.
        probe = types.ModuleType("proxsuite.instructionset")
        probe.has_AVX512F = lambda: False  # type: ignore[attr-defined]
        probe.has_AVX2 = lambda: False  # type: ignore[attr-defined]
        sys.modules["proxsuite.instructionset"] = probe
        try:
            import proxsuite
        finally:
            del sys.modules["proxsuite.instructionset"]
    else:
        import proxsuite
    build = getattr(getattr(proxsuite, "_submodule", None), "__name__", "unknown")
    return proxsuite.proxqp, build.rsplit(".", 1)[-1]


proxqp, PROXSUITE_BUILD = _load_proxqp()
#: True if the loaded ProxSuite build gives bitwise reproducible solutions (the SSE2 one).
REPRODUCIBLE_BUILD = PROXSUITE_BUILD == "proxsuite_pywrap"

_SOLVED = proxqp.PROXQP_SOLVED
_GUESSES = {
    "shifted": proxqp.InitialGuess.WARM_START,
    "equality": proxqp.InitialGuess.EQUALITY_CONSTRAINED_INITIAL_GUESS,
    "cold": proxqp.InitialGuess.NO_INITIAL_GUESS,
}


@dataclass(frozen=True)
class ProxQPSettings:
    """ProxSuite settings of the MPC's workspaces (validated; defaults in docs/controller.md).

    Attributes
    ----------
    eps_abs : float
        Absolute tolerance on ProxSuite's (scaled-unit) residuals, > 0. Default 1e-9: chosen
        by the first-move error against an exact active-set solution (1.1e-9 of the input
        range on the paper scenario; 1.8e-6 at 1e-6).
    eps_rel : float
        Relative tolerance, >= 0 (default 0).
    max_iter : int
        Iteration limit per solve (default 1000).
    initial_guess : {"shifted", "equality", "cold"}
        ``"shifted"``: the caller's warm start (the MPC's plan shifted by one step).
        ``"equality"``, ``"cold"``: ProxSuite's equality-constrained guess, no guess.
    warm_mu_in : float
        ``default_mu_in`` of warm-started solves that are given duals (item 6), > 1e-5.
    """

    eps_abs: float = 1.0e-9
    eps_rel: float = 0.0
    max_iter: int = 1000
    initial_guess: Literal["shifted", "equality", "cold"] = "shifted"
    warm_mu_in: float = 1.0e-4

    def __post_init__(self) -> None:
        for name in ("eps_abs", "warm_mu_in"):
            value = getattr(self, name)
            if not is_real(value) or not np.isfinite(value) or value <= 0.0:
                raise MPCError(f"{name}: expected a finite float > 0, got {value!r}")
            object.__setattr__(self, name, float(value))
        if self.warm_mu_in <= 1.0e-5:
            raise MPCError(
                f"warm_mu_in: must be > 1e-5 (ProxSuite cold-restarts below), got {self.warm_mu_in}"
            )
        object.__setattr__(self, "eps_rel", as_nonnegative_float("eps_rel", self.eps_rel))
        object.__setattr__(self, "max_iter", as_positive_int("max_iter", self.max_iter))
        if self.initial_guess not in _GUESSES:
            raise MPCError(
                f"initial_guess: expected one of {sorted(_GUESSES)}, got {self.initial_guess!r}"
            )


class ProxQPWorkspace:
    """One ProxSuite dense workspace: ``min 1/2 x^T H x + g^T x``, box, ``n_rows`` rows.

    ``l_box <= x <= u_box`` uses ProxSuite's box interface; the rows ``l <= C x <= u`` are
    fixed in number, their matrix may change at every solve. Allocates nothing per solve
    except what ProxSuite itself does.

    Parameters
    ----------
    H : ndarray, shape (n, n)
        Hessian, symmetric positive definite.
    l_box, u_box : ndarray, shape (n,)
        Box bounds (infinite entries allowed).
    n_rows : int
        Number of general rows (0: box only).
    settings : ProxQPSettings
    C : ndarray, shape (n_rows, n), optional
        The rows' matrix, if it is constant (also used for ProxSuite's preconditioner).
    max_iter : int, optional
        Iteration limit of this workspace (default ``settings.max_iter``).
    preconditioner : bool, optional
        Let ProxSuite equilibrate the problem (Ruiz), default True. Give False when the row
        matrix changes between solves: the equilibration is computed once, from the
        matrix given here, and ProxSuite's convergence test is made in the equilibrated
        units, so stale row scales end solves early (first moves 2e-5 off, measured on
        the working-set QP; item 9).
    """

    def __init__(
        self,
        H: FloatArray,
        l_box: FloatArray,
        u_box: FloatArray,
        n_rows: int,
        settings: ProxQPSettings,
        *,
        C: FloatArray | None = None,
        max_iter: int | None = None,
        preconditioner: bool = True,
    ) -> None:
        n = H.shape[0]
        self.n, self.n_rows = n, int(n_rows)
        self._settings = settings
        self._qp = proxqp.dense.QP(n, 0, self.n_rows, True)
        st = self._qp.settings
        st.eps_abs = settings.eps_abs
        st.eps_rel = settings.eps_rel
        st.max_iter = settings.max_iter if max_iter is None else int(max_iter)
        st.initial_guess = _GUESSES[settings.initial_guess]
        st.verbose = False
        st.eps_primal_inf = 0.0  # item 5
        self._default_mu_in = float(st.default_mu_in)
        self._warm = settings.initial_guess == "shifted"
        self._H = np.ascontiguousarray(H, dtype=float)
        self._l_box, self._u_box = np.array(l_box, dtype=float), np.array(u_box, dtype=float)
        self._C0 = (
            None
            if not self.n_rows
            else (np.zeros((self.n_rows, n)) if C is None else np.ascontiguousarray(C, dtype=float))
        )
        self._preconditioner = bool(preconditioner)
        self.status = "PROXQP_NOT_RUN"
        self.iterations = 0
        self.reset()

    def reset(self) -> None:
        """Initialise the workspace again: the next solve is cold (item 4) and nothing of
        earlier solves survives, so a reset controller repeats a fresh one bit for bit."""
        n, qp = self.n, self._qp
        g0 = np.zeros(n)
        if self.n_rows:
            lo = np.full(self.n_rows, -np.inf)
            hi = np.full(self.n_rows, np.inf)
            qp.init(
                self._H,
                g0,
                None,
                None,
                self._C0,
                lo,
                hi,
                self._l_box,
                self._u_box,
                compute_preconditioner=self._preconditioner,
            )
        else:
            qp.init(
                self._H,
                g0,
                None,
                None,
                None,
                None,
                None,
                self._l_box,
                self._u_box,
                compute_preconditioner=self._preconditioner,
            )
        qp.settings.default_mu_in = self._default_mu_in
        self._results = qp.results
        self._info = self._results.info
        #: Primal solution of the last solve, shape (n,): a view into ProxSuite's vector.
        self.x: FloatArray = self._results.x
        #: Duals of the last solve, shape (n_rows + n,): rows first, then the box (a view).
        self.z: FloatArray = self._results.z
        self._first = True

    def solve(
        self,
        g: FloatArray,
        x_warm: FloatArray | None = None,
        z_warm: FloatArray | None = None,
        *,
        C: FloatArray | None = None,
        lo: FloatArray | None = None,
        hi: FloatArray | None = None,
    ) -> bool:
        """Update the per-solve data and solve; return True if ProxSuite reports solved.

        Parameters
        ----------
        g : ndarray, shape (n,)
        x_warm : ndarray, shape (n,), optional
            Primal warm start (used with ``initial_guess="shifted"``, not on a first solve).
        z_warm : ndarray, shape (n_rows + n,), optional
            Dual warm start, rows then box, in ProxSuite's sign convention (> 0 at an upper
            bound, < 0 at a lower one). Without it the duals start at zero.
        C, lo, hi : ndarray, optional
            New row matrix (n_rows, n) and bounds (n_rows,); None keeps the previous ones.

        After the call :attr:`x`, :attr:`z`, :attr:`status` and :attr:`iterations` hold the
        result (``x`` and ``z`` are ProxSuite's own vectors: copy what you keep).
        """
        qp = self._qp
        if self.n_rows:
            qp.update(g=g, C=C, l=lo, u=hi)  # item 2
        else:
            qp.update(g=g)
        st = qp.settings
        if self._first or not self._warm or x_warm is None:
            st.default_mu_in = self._default_mu_in
        else:  # item 3: the warm start goes into ProxSuite's own vectors
            self.x[:] = x_warm
            if z_warm is not None:
                self.z[:] = z_warm
            st.default_mu_in = self._settings.warm_mu_in  # item 6
        qp.solve()
        self._first = False
        info = self._info
        self.iterations = int(info.iter)
        status = info.status
        ok = status == _SOLVED and bool(np.isfinite(self.x).all())
        self.status = status.name
        return ok
