"""The MPC's loop, linearised: its control law as a state-space system, and the closed loop.

While no constraint is active the MPC with its Kalman filter is a linear time-invariant
controller: the unconstrained QP's solution is ``z = -H^-1 g`` and ``g`` is affine in the
estimate, the previous input and the reference. :func:`linear_controller` returns that law
as a discrete state-space system from ``[y; r]`` to ``u``; :func:`close_loop` closes it
around any discrete plant model (another number of modes, another rig, a predictor
error) and :func:`loop_analysis` gives what a control engineer checks first: the
closed-loop poles, gain and phase margins per loop (loop at a time, at the plant inputs
and at its outputs), and the peaks of the sensitivity functions. :func:`stability_boundary`
finds where a one-parameter family of plants stops being stable.

Everything here is linear: input saturation, rate and output bounds are absent (the
controller is the MPC only while none of them is active), and so is the FEM truth's
geometric nonlinearity. ``docs/controller.md`` ("The loop's linear analysis") compares
the predicted boundary with the EI study on the FEM.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from mpc.errors import MPCError
from mpc.validation import FloatArray, as_matrix, frozen

__all__ = [
    "ClosedLoop",
    "LinearController",
    "LoopAnalysis",
    "LoopMargins",
    "close_loop",
    "linear_controller",
    "loop_analysis",
    "stability_boundary",
]


@dataclass(frozen=True, eq=False)
class LinearController:
    """The unconstrained MPC law ``x_c(k+1) = A x_c + B [y; r]``, ``u = C x_c + D [y; r]``.

    The controller state is ``x_c = [x_hat(k|k-1); u(k-1)]`` (the Kalman filter's prior
    estimate and the previous input). ``r`` is the constant set point of ``LinearMPC.step``
    (shape (ny,)); the affine term ``u0`` (from ``input_target``) is added to u.

    Attributes
    ----------
    A : ndarray, shape (n_c, n_c)
    B : ndarray, shape (n_c, 2 ny)
        Columns: y (ny) then r (ny).
    C : ndarray, shape (nu, n_c)
    D : ndarray, shape (nu, 2 ny)
    u0 : ndarray, shape (nu,)
        Constant input offset, V (zero unless the MPC has input weights with a target).
    b0 : ndarray, shape (n_c,)
        The state offset it causes, ``x_c(k+1) = A x_c + B [y; r] + b0``.
    Ts : float
        Sample time, s.
    nu, ny : int
    """

    A: FloatArray
    B: FloatArray
    C: FloatArray
    D: FloatArray
    u0: FloatArray
    b0: FloatArray
    Ts: float
    nu: int
    ny: int

    @property
    def By(self) -> FloatArray:
        """Input matrix of the measurement y, shape (n_c, ny)."""
        return self.B[:, : self.ny]

    @property
    def Dy(self) -> FloatArray:
        """Feedthrough of the measurement y, shape (nu, ny)."""
        return self.D[:, : self.ny]

    def simulate(self, Y: FloatArray, r: FloatArray, x0: FloatArray | None = None) -> FloatArray:
        """Inputs u(0..N-1), shape (N, nu), V, for measurements ``Y`` (N, ny) and set point r."""
        Y = np.asarray(Y, dtype=float)
        r = np.asarray(r, dtype=float)
        x = np.zeros(self.A.shape[0]) if x0 is None else np.array(x0, dtype=float)
        U = np.zeros((Y.shape[0], self.nu))
        for k, y in enumerate(Y):
            w = np.concatenate([y, r])
            U[k] = self.C @ x + self.D @ w + self.u0
            x = self.A @ x + self.B @ w + self.b0
        return U


def linear_controller(mpc: object) -> LinearController:
    """The unconstrained control law of a :class:`mpc.LinearMPC` with a Kalman filter.

    Parameters
    ----------
    mpc : LinearMPC
        Its estimator must be linear in y in the "current" form (``KalmanEstimator``:
        ``x_hat(k|k) = x_hat(k|k-1) + M (y - C_m x_hat(k|k-1))``, attribute ``gain``; C_m
        its ``measurement_matrix`` when it has one, else its ``C``).

    Returns
    -------
    LinearController
        Equal to ``mpc.step`` (constant reference) while no bound is active, from the
        state after ``mpc.reset()`` (``x_c = 0`` with ``u(-1) = 0``).

    Raises
    ------
    MPCError
        Naming ``mpc`` if its estimator has no gain (e.g. full-state feedback).
    """
    est = getattr(mpc, "estimator", None)
    q = getattr(mpc, "qp_data", None)
    if est is None or q is None or not hasattr(est, "gain"):
        raise MPCError(
            "mpc: linear_controller needs a LinearMPC with a KalmanEstimator (an estimator "
            "with a constant gain); got one without"
        )
    pb = q.problem
    nu, ny = pb.nu, pb.ny
    A, B = np.asarray(est.A), np.asarray(est.B)
    # What the filter reads (a sensor behind a high-pass: not the predicted C)
    Cm = np.asarray(getattr(est, "measurement_matrix", est.C))
    M = np.asarray(est.gain)
    na = A.shape[0]
    F = np.eye(na) - M @ Cm
    # first move of the unconstrained optimum: u = su * (-H^-1 g)[:nu]
    Hinv_rows = np.linalg.solve(q.H, np.eye(q.nz))[:nu]  # H symmetric: rows of H^-1
    su = np.asarray(pb.input_scale)[:, None]
    G_x, G_u = np.asarray(q.G_x), np.asarray(q.G_u)
    G_r = np.asarray(q.G_w)[:, na + nu :]
    Kx = -su * (Hinv_rows @ G_x)
    Ku = -su * (Hinv_rows @ G_u)
    Kr = -su * (Hinv_rows @ G_r)
    u0 = -su[:, 0] * (Hinv_rows @ np.asarray(q.g0))
    Ac = np.block([[A @ F + B @ Kx @ F, B @ Ku], [Kx @ F, Ku]])
    Bc = np.block([[A @ M + B @ Kx @ M, B @ Kr], [Kx @ M, Kr]])
    Cc = np.hstack([Kx @ F, Ku])
    Dc = np.hstack([Kx @ M, Kr])
    b0 = np.concatenate([B @ u0, u0])  # the offset enters the estimate through B u
    return LinearController(
        frozen(Ac), frozen(Bc), frozen(Cc), frozen(Dc), frozen(u0), frozen(b0), float(pb.Ts), nu, ny
    )


@dataclass(frozen=True, eq=False)
class ClosedLoop:
    """The plant and the linear controller in feedback, ``x(k+1) = A x + B r``.

    Attributes
    ----------
    A : ndarray, shape (n_p + n_c, n_p + n_c)
        State matrix of ``[x_plant; x_controller]``.
    B : ndarray, shape (n_p + n_c, ny)
        From the set point r.
    C_y, D_y : ndarray
        Plant outputs ``y = C_y x + D_y r``.
    C_u, D_u : ndarray
        Plant inputs ``u = C_u x + D_u r``.
    poles : ndarray of complex
        Eigenvalues of A (discrete, |z| < 1 stable).
    spectral_radius : float
        max |pole|.
    Ts : float
    """

    A: FloatArray
    B: FloatArray
    C_y: FloatArray
    D_y: FloatArray
    C_u: FloatArray
    D_u: FloatArray
    poles: np.ndarray
    spectral_radius: float
    Ts: float

    @property
    def stable(self) -> bool:
        """True if every pole is strictly inside the unit circle."""
        return self.spectral_radius < 1.0

    def continuous_poles(self) -> np.ndarray:
        """The poles as s = ln(z) / Ts, rad/s (principal branch; z = 0 gives -inf)."""
        z = self.poles.astype(complex)
        s = np.full(z.shape, -np.inf, dtype=complex)
        nz = z != 0
        s[nz] = np.log(z[nz]) / self.Ts
        return s


def _plant_matrices(plant: object, nu: int, ny: int, Ts: float) -> tuple[FloatArray, ...]:
    for attr in ("A", "B", "C"):
        if not hasattr(plant, attr):
            raise MPCError(f"plant: needs attribute {attr!r} (a discrete model A, B, C, D, Ts)")
    Ap = as_matrix("plant.A", plant.A, (None, None))  # type: ignore[attr-defined]
    n = Ap.shape[0]
    Bp = as_matrix("plant.B", plant.B, (n, nu))  # type: ignore[attr-defined]
    Cp = as_matrix("plant.C", plant.C, (ny, n))  # type: ignore[attr-defined]
    D = getattr(plant, "D", None)
    Dp = np.zeros((ny, nu)) if D is None else as_matrix("plant.D", D, (ny, nu))
    pTs = getattr(plant, "Ts", Ts)
    if pTs is None or abs(float(pTs) - Ts) > 1e-12 * Ts:
        raise MPCError(f"plant: sample time {pTs} s differs from the controller's {Ts} s")
    return Ap, Bp, Cp, Dp


def close_loop(controller: LinearController, plant: object) -> ClosedLoop:
    """Close ``controller`` around a discrete plant model (negative feedback through u = K y).

    Parameters
    ----------
    controller : LinearController
    plant : DiscreteModel
        ``A`` (n, n), ``B`` (n, nu), ``C`` (ny, n), optional ``D`` (ny, nu), same ``Ts``:
        inputs and outputs as the controller's (e.g. an N-mode ``AssumedModesModel`` of any
        rig, discretised at the controller's sample time).

    Raises
    ------
    MPCError
        Naming ``plant`` for wrong shapes or sample time, or an algebraic loop that has no
        solution (``I - D_c D_p`` singular).
    """
    K = controller
    nu, ny = K.nu, K.ny
    Ap, Bp, Cp, Dp = _plant_matrices(plant, nu, ny, K.Ts)
    Dy, Dr = K.D[:, :ny], K.D[:, ny:]
    By, Br = K.B[:, :ny], K.B[:, ny:]
    Q = np.eye(nu) - Dy @ Dp
    try:
        Qi = np.linalg.inv(Q)
    except np.linalg.LinAlgError as exc:
        raise MPCError("plant: the loop through D has no solution (I - D_c D_p singular)") from exc
    # u = Qi (K.C xc + Dy Cp x + Dr r)
    Cu = Qi @ np.hstack([Dy @ Cp, K.C])
    Du = Qi @ Dr
    n = Ap.shape[0]
    Cy = np.hstack([Cp, np.zeros((ny, K.A.shape[0]))]) + Dp @ Cu
    Dyr = Dp @ Du
    A = np.block([[Ap, np.zeros((n, K.A.shape[0]))], [By @ Cp, K.A]])
    A = A + np.vstack([Bp, By @ Dp]) @ Cu
    B = np.vstack([Bp @ Du, By @ Dp @ Du + Br])
    poles = np.linalg.eigvals(A)
    return ClosedLoop(
        frozen(A),
        frozen(B),
        frozen(Cy),
        frozen(Dyr),
        frozen(Cu),
        frozen(Du),
        poles,
        float(np.max(np.abs(poles))),
        K.Ts,
    )


@dataclass(frozen=True)
class LoopMargins:
    """Margins of one loop broken at a time (the others closed).

    Attributes
    ----------
    location : str
        ``"input"`` or ``"output"`` of the plant.
    index : int
        Which input (0 v_m, 1 v_p) or output (0 v_theta, 1 v_oc).
    gain_margin_db : float
        Smallest factor (dB) by which the loop gain can grow (or shrink, negative) before
        instability, over the phase crossovers; inf if the phase never crosses -180 deg.
    gain_margin_frequency : float
        rad/s.
    phase_margin_deg : float
        Smallest phase margin over the gain crossovers, deg; inf if |L| never crosses 1.
    phase_margin_frequency : float
        rad/s.
    """

    location: str
    index: int
    gain_margin_db: float
    gain_margin_frequency: float
    phase_margin_deg: float
    phase_margin_frequency: float


@dataclass(frozen=True, eq=False)
class LoopAnalysis:
    """What :func:`loop_analysis` finds.

    Attributes
    ----------
    closed_loop : ClosedLoop
    margins : tuple of LoopMargins
        Every input loop, then every output loop.
    input_sensitivity_peak, output_sensitivity_peak : float
        max over frequency of the largest singular value of ``(I + L_i)^-1`` at the plant
        input and ``(I + L_o)^-1`` at its output.
    input_sensitivity_frequency, output_sensitivity_frequency : float
        Where the peaks are, rad/s.
    frequencies : ndarray
        The frequency grid, rad/s (up to the Nyquist frequency).
    """

    closed_loop: ClosedLoop
    margins: tuple[LoopMargins, ...]
    input_sensitivity_peak: float
    input_sensitivity_frequency: float
    output_sensitivity_peak: float
    output_sensitivity_frequency: float
    frequencies: FloatArray


def _freq_response(
    A: FloatArray, B: FloatArray, C: FloatArray, D: FloatArray, z: np.ndarray
) -> np.ndarray:
    """G(z) = C (zI - A)^-1 B + D at every z, shape (len(z), ny, nu); by eigendecomposition
    when A is diagonalisable (well conditioned), else by solves."""
    n = A.shape[0]
    out = np.empty((len(z), C.shape[0], B.shape[1]), dtype=complex)
    w, V = np.linalg.eig(A)
    if np.linalg.cond(V) < 1e8:
        Ct = C @ V
        Bt = np.linalg.solve(V, B)
        for i, zi in enumerate(z):
            out[i] = (Ct / (zi - w)) @ Bt + D
    else:
        eye = np.eye(n)
        for i, zi in enumerate(z):
            out[i] = C @ np.linalg.solve(zi * eye - A, B) + D
    return out


def _margins_siso(L: np.ndarray, w: FloatArray) -> tuple[float, float, float, float]:
    """Gain and phase margins of a negative-feedback loop transfer L(e^{jw Ts}) on grid w."""
    gm, gm_w, pm, pm_w = np.inf, np.nan, np.inf, np.nan
    mag = np.abs(L)
    ph = np.unwrap(np.angle(L))
    # phase crossovers: Im(l) changes sign with Re(l) < 0 (l crosses the negative real axis)
    im = L.imag
    for i in np.flatnonzero(np.sign(im[:-1]) != np.sign(im[1:])):
        t = im[i] / (im[i] - im[i + 1])
        re = L.real[i] + t * (L.real[i + 1] - L.real[i])
        if re < 0.0:
            g = -20.0 * np.log10(-re)
            if abs(g) < abs(gm):
                gm, gm_w = g, w[i] + t * (w[i + 1] - w[i])
    # at the Nyquist frequency (z = -1) L is real: a crossover if it is negative there
    end = L[-1]
    if abs(end.imag) <= 1e-9 * abs(end) and end.real < 0.0:
        g = -20.0 * np.log10(-end.real)
        if abs(g) < abs(gm):
            gm, gm_w = g, float(w[-1])
    # gain crossovers: |L| crosses 1
    for i in np.flatnonzero(np.sign(mag[:-1] - 1.0) != np.sign(mag[1:] - 1.0)):
        t = (mag[i] - 1.0) / (mag[i] - mag[i + 1])
        phase = ph[i] + t * (ph[i + 1] - ph[i])
        p = (np.degrees(phase) + 180.0) % 360.0
        p = p - 360.0 if p > 180.0 else p
        if abs(p) < abs(pm):
            pm, pm_w = p, w[i] + t * (w[i + 1] - w[i])
    return float(gm), float(gm_w), float(pm), float(pm_w)


def loop_analysis(
    controller: LinearController, plant: object, *, n_frequencies: int = 4000
) -> LoopAnalysis:
    """Closed-loop poles, margins per loop and sensitivity peaks of the linear loop.

    The loop is broken at each plant input (and then at each output) in turn, with the
    other loops closed ("loop at a time"); the return ratio is that of negative feedback,
    so a gain margin is the factor the loop gain may be multiplied by, a phase margin the
    phase lag that may be added, before that loop goes unstable. Frequencies on a
    logarithmic grid from 1e-3 rad/s to the Nyquist frequency pi / Ts (included).

    Parameters
    ----------
    controller : LinearController
    plant : DiscreteModel
        As for :func:`close_loop`.
    n_frequencies : int
        Grid size.
    """
    K = controller
    cl = close_loop(K, plant)
    nu, ny = K.nu, K.ny
    Ap, Bp, Cp, Dp = _plant_matrices(plant, nu, ny, K.Ts)
    w = np.geomspace(1e-3, np.pi / K.Ts, n_frequencies)  # ends at Nyquist, z = -1
    z = np.exp(1j * w * K.Ts)
    P = _freq_response(Ap, Bp, Cp, Dp, z)  # (nw, ny, nu)
    Kc = _freq_response(K.A, K.By, K.C, K.Dy, z)  # u = Kc y (nw, nu, ny)
    margins: list[LoopMargins] = []
    # at the input: u -> y -> u is G_in = Kc P (positive-feedback map), L_in = -G_in
    Gin = Kc @ P
    Gout = P @ Kc
    for loc, G in (("input", Gin), ("output", Gout)):
        m = G.shape[1]
        for i in range(m):
            o = [j for j in range(m) if j != i]
            if o:
                Goo = G[:, o][:, :, o]
                Gio = G[:, i, o]
                Goi = G[:, o, i]
                inv = np.linalg.solve(np.eye(len(o))[None] - Goo, Goi[..., None])[..., 0]
                g = G[:, i, i] + np.einsum("kj,kj->k", Gio, inv)
            else:
                g = G[:, i, i]
            margins.append(LoopMargins(loc, i, *_margins_siso(-g, w)))
    Sin = np.linalg.inv(np.eye(nu)[None] - Gin)
    Sout = np.linalg.inv(np.eye(ny)[None] - Gout)
    sin = np.linalg.svd(Sin, compute_uv=False)[:, 0]
    sout = np.linalg.svd(Sout, compute_uv=False)[:, 0]
    return LoopAnalysis(
        cl,
        tuple(margins),
        float(sin.max()),
        float(w[np.argmax(sin)]),
        float(sout.max()),
        float(w[np.argmax(sout)]),
        frozen(w),
    )


def stability_boundary(
    closed_loop_of: Callable[[float], ClosedLoop],
    values: Sequence[float],
    *,
    tol: float = 1e-4,
) -> list[tuple[float, float, bool]]:
    """Where a one-parameter family of closed loops changes between stable and unstable.

    Parameters
    ----------
    closed_loop_of : callable
        ``closed_loop_of(value) -> ClosedLoop`` (e.g. a predictor error -> the loop of the
        MPC designed on that predictor around the true plant).
    values : sequence of float
        A grid of the parameter, increasing; each interval whose ends differ in stability
        is bisected.
    tol : float
        Bisection tolerance on the parameter.

    Returns
    -------
    list of (value, spectral_radius, stable_above)
        One entry per crossing: the parameter value where the spectral radius crosses 1,
        the radius there, and whether the loop is stable just above it.
    """
    vals = [float(v) for v in values]
    if len(vals) < 2 or any(b <= a for a, b in itertools.pairwise(vals)):
        raise MPCError(f"values: expected an increasing grid of at least 2 values, got {values!r}")
    rho = [closed_loop_of(v).spectral_radius for v in vals]
    out: list[tuple[float, float, bool]] = []
    for (a, b), (ra, rb) in zip(itertools.pairwise(vals), itertools.pairwise(rho), strict=True):
        if (ra < 1.0) == (rb < 1.0):
            continue
        sa = ra < 1.0
        while b - a > tol:
            c = 0.5 * (a + b)
            rc = closed_loop_of(c).spectral_radius
            if (rc < 1.0) == sa:
                a = c
            else:
                b = c
        v = 0.5 * (a + b)
        out.append((v, closed_loop_of(v).spectral_radius, not sa))
    return out
