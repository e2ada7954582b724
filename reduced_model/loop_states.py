"""State-space augmentations for a sampled loop's known imperfections (rig-agnostic).

A predictor that knows its loop carries the loop's dynamics as states (docs/controller.md,
"The loop-aware design"). Three generic building blocks, each exact and each the identity
when its imperfection is absent (no state added, the matrices returned unchanged):

* :func:`add_output_high_pass`: a first-order high-pass ``tau s / (1 + tau s)`` between
  one output and its measurement (docs/modeling.md I7: a piezo film's capacitance ``C_c``
  read by an input resistance ``R``, ``tau = R C_c``), as the low-passed part ``l``
  (``l' = (y - l) / tau``) that the measurement loses, ``m = y - l``;
* :func:`add_input_lags`: a first-order lag ``1 / (1 + tau_i s)`` in front of input i
  (I3: an amplifier's small-signal bandwidth), one state per lagged input;
* :func:`discretize_delayed`: the exact zero-order-hold discretization with a fractional
  input delay ``0 <= tau_d <= Ts`` (I1; Astrom and Wittenmark, *Computer-Controlled
  Systems*, 2.3), one block of states holding ``u_{k-1}``.

The continuous system is a :class:`LoopStateSpace`: the physical outputs ``y = C x + D u``
(what a controller weighs) and the measured ones ``y_m = C_m x + D_m u`` (what a filter
reads; equal unless a high-pass was added).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from fem_plant.errors import InputError
from reduced_model.discrete import DiscreteModel, check_time_step, zoh_discretize, zoh_matrices

__all__ = [
    "LoopStateSpace",
    "add_input_lags",
    "add_output_high_pass",
    "discretize_delayed",
    "zoh_delay_matrices",
]


@dataclass(frozen=True, eq=False)
class LoopStateSpace:
    """A continuous ``x' = A x + B u``, ``y = C x + D u``, ``y_m = C_m x + D_m u``.

    Attributes
    ----------
    A, B : ndarray, shapes (n, n), (n, n_u)
        Dynamics, 1/s and state units per input unit per s.
    C, D : ndarray, shapes (n_y, n), (n_y, n_u)
        The physical outputs (a controller's cost).
    C_measured, D_measured : ndarray, shapes (n_y, n), (n_y, n_u)
        The measured outputs (a filter's measurement model); C, D when None is given.
    state_names : tuple of str
        One per state (or empty).
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    C_measured: np.ndarray = None  # type: ignore[assignment]  # None: C (set at init)
    D_measured: np.ndarray = None  # type: ignore[assignment]  # None: D
    state_names: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        a = np.asarray(self.A, dtype=float)
        if a.ndim != 2 or a.shape[0] != a.shape[1]:
            raise InputError(f"A must be a square 2-D array, got shape {a.shape}")
        n = a.shape[0]
        b = np.asarray(self.B, dtype=float)
        c = np.asarray(self.C, dtype=float)
        if b.ndim != 2 or b.shape[0] != n:
            raise InputError(f"B must be 2-D with {n} rows, got shape {b.shape}")
        if c.ndim != 2 or c.shape[1] != n:
            raise InputError(f"C must be 2-D with {n} columns, got shape {c.shape}")
        nu, ny = b.shape[1], c.shape[0]
        d = np.asarray(self.D, dtype=float)
        if d.shape != (ny, nu):
            raise InputError(f"D must have shape {(ny, nu)}, got {d.shape}")
        cm = c if self.C_measured is None else np.asarray(self.C_measured, dtype=float)
        dm = d if self.D_measured is None else np.asarray(self.D_measured, dtype=float)
        if cm.shape != c.shape or dm.shape != d.shape:
            raise InputError(
                f"C_measured, D_measured must have the shapes of C, D {c.shape}, {d.shape}, "
                f"got {cm.shape}, {dm.shape}"
            )
        for name, arr in (("A", a), ("B", b), ("C", c), ("D", d), ("C_measured", cm),
                          ("D_measured", dm)):
            if not np.all(np.isfinite(arr)):
                raise InputError(f"{name} must be finite")
        names = tuple(self.state_names)
        if names and len(names) != n:
            raise InputError(f"state_names must have {n} entries, got {len(names)}")
        for field, value in (("A", a), ("B", b), ("C", c), ("D", d), ("C_measured", cm),
                             ("D_measured", dm), ("state_names", names)):
            object.__setattr__(self, field, value)

    @property
    def n_states(self) -> int:
        """Number of states n."""
        return int(self.A.shape[0])

    @property
    def n_inputs(self) -> int:
        """Number of inputs n_u."""
        return int(self.B.shape[1])


def _time_constant(name: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.floating):
        raise InputError(f"{name}: must be a time constant in s, got {value!r}")
    tau = float(value)
    if not (tau >= 0.0 and math.isfinite(tau)) and tau != math.inf:
        raise InputError(f"{name}: must be a time constant >= 0 s (inf: none), got {value!r}")
    return tau


def add_output_high_pass(
    ss: LoopStateSpace, output: int, time_constant: float, name: str = "hp"
) -> LoopStateSpace:
    """Measure output ``output`` through the high-pass ``tau s / (1 + tau s)``.

    The state added is the part the high-pass takes away, ``l' = (y_j - l) / tau``, so the
    measurement is ``m_j = y_j - l`` (docs/modeling.md I7; at rest ``l = y_j``, ``m_j = 0``);
    the physical output ``y_j`` stays in ``C``, the measured one goes to ``C_measured``.

    Parameters
    ----------
    ss : LoopStateSpace
    output : int
        Index of the output, in ``[0, n_y)``.
    time_constant : float
        ``tau``, s (``R C_c`` for a film); ``inf`` or 0 adds nothing (the ideal measurement
        and, for 0, no measurement at all, refused).
    name : str
        The added state's name.

    Raises
    ------
    InputError
        Naming ``output`` or ``time_constant``.
    """
    ny = ss.C.shape[0]
    if isinstance(output, bool) or not isinstance(output, int | np.integer) or not (
        0 <= int(output) < ny
    ):
        raise InputError(f"output: must be an output index in [0, {ny}), got {output!r}")
    tau = _time_constant("time_constant", time_constant)
    if tau == math.inf:
        return ss
    if tau == 0.0:
        raise InputError("time_constant: a high-pass with tau = 0 s measures nothing, got 0")
    j = int(output)
    n = ss.n_states
    a = np.zeros((n + 1, n + 1))
    a[:n, :n] = ss.A
    a[n, :n] = ss.C[j] / tau
    a[n, n] = -1.0 / tau
    b = np.vstack([ss.B, ss.D[j][None, :] / tau])
    c = np.hstack([ss.C, np.zeros((ny, 1))])
    cm = np.hstack([ss.C_measured, np.zeros((ny, 1))])
    cm[j, n] -= 1.0
    names = (*ss.state_names, name) if ss.state_names else ()
    return LoopStateSpace(a, b, c, ss.D, cm, ss.D_measured, names)


def add_input_lags(
    ss: LoopStateSpace, time_constants: Sequence[float], names: Sequence[str] = ()
) -> LoopStateSpace:
    """Put the first-order lag ``1 / (1 + tau_i s)`` in front of every input with
    ``tau_i > 0`` (docs/modeling.md I3): its output ``a_i`` (``a_i' = (u_i - a_i) / tau_i``)
    becomes a state and drives the system where ``u_i`` did, feedthrough included
    (``D[:, i]`` moves into ``C``).

    Parameters
    ----------
    ss : LoopStateSpace
    time_constants : sequence of float, shape (n_u,)
        ``tau_i``, s; 0 for an input without a lag (nothing added for it).
    names : sequence of str, optional
        One name per input (default ``u0``, ``u1``, ...); the lag state of input i is
        named ``"<name>_lag"``.

    Raises
    ------
    InputError
        Naming ``time_constants`` (length, a negative or non-finite value).
    """
    nu = ss.n_inputs
    taus = list(time_constants)
    if len(taus) != nu:
        raise InputError(f"time_constants: must give one per input ({nu}), got {len(taus)}")
    taus = [_time_constant(f"time_constants[{i}]", t) for i, t in enumerate(taus)]
    if any(t == math.inf for t in taus):
        raise InputError(f"time_constants: must be finite, got {list(time_constants)}")
    lagged = [i for i, t in enumerate(taus) if t > 0.0]
    if not lagged:
        return ss
    labels = list(names) if names else [f"u{i}" for i in range(nu)]
    n, k = ss.n_states, len(lagged)
    a = np.zeros((n + k, n + k))
    a[:n, :n] = ss.A
    b = np.zeros((n + k, nu))
    b[:n] = ss.B
    c = np.hstack([ss.C, np.zeros((ss.C.shape[0], k))])
    cm = np.hstack([ss.C_measured, np.zeros((ss.C.shape[0], k))])
    d, dm = ss.D.copy(), ss.D_measured.copy()
    for col, i in enumerate(lagged):
        s = n + col
        a[:n, s] = ss.B[:, i]  # the plant is driven by the lag's output
        b[:n, i] = 0.0
        a[s, s] = -1.0 / taus[i]
        b[s, i] = 1.0 / taus[i]
        c[:, s], d[:, i] = ss.D[:, i], 0.0
        cm[:, s], dm[:, i] = ss.D_measured[:, i], 0.0
    state_names = (*ss.state_names, *(f"{labels[i]}_lag" for i in lagged)) if ss.state_names else ()
    return LoopStateSpace(a, b, c, d, cm, dm, state_names)


def zoh_delay_matrices(
    a: np.ndarray, b: np.ndarray, Ts: float, delay: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact ZOH discretization of ``x' = a x + b u(t - tau_d)``, ``0 <= tau_d <= Ts``.

    With ``u`` held at ``u_k`` over ``[t_k, t_{k+1})`` (Astrom and Wittenmark, 2.3)::

        x_{k+1} = Phi x_k + Gamma_1 u_{k-1} + Gamma_0 u_k,   Phi = e^{a Ts},
        Gamma_0 = int_0^{Ts - tau_d} e^{a s} ds b,
        Gamma_1 = e^{a (Ts - tau_d)} int_0^{tau_d} e^{a s} ds b.

    Returns
    -------
    phi : ndarray, shape (n, n)
    gamma0, gamma1 : ndarray, shape (n, n_u)
        ``gamma1`` is zero for ``tau_d = 0``, ``gamma0`` for ``tau_d = Ts``.

    Raises
    ------
    InputError
        Naming ``delay`` outside ``[0, Ts]``.
    """
    ts = check_time_step("Ts", Ts)
    tau = _time_constant("delay", delay)
    if tau > ts:
        raise InputError(f"delay: must be in [0, Ts = {ts!r} s], got {delay!r} s")
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    n, nu = b.shape
    if tau == 0.0:
        phi, gamma0 = zoh_matrices(a, b, ts)
        return phi, gamma0, np.zeros((n, nu))
    if tau == ts:
        phi, gamma1 = zoh_matrices(a, b, ts)
        return phi, np.zeros((n, nu)), gamma1
    phi_h, gamma0 = zoh_matrices(a, b, ts - tau)  # the part of the sample after the switch
    _, g_d = zoh_matrices(a, b, tau)  # before it, u_{k-1} still applied
    phi = scipy.linalg.expm(a * ts)
    return phi, gamma0, phi_h @ g_d


def discretize_delayed(
    ss: LoopStateSpace,
    Ts: float,
    delay: float = 0.0,
    *,
    input_names: Sequence[str] = (),
    output_names: Sequence[str] = (),
) -> tuple[DiscreteModel, np.ndarray]:
    """The sampled loop's discrete model: ZOH, input delay ``tau_d``, outputs read at t_k.

    ``y_k`` is read at ``t_k`` while the input of the previous sample is still applied
    (the computation of ``u_k`` needs ``y_k``; with a delay ``u_k`` acts only from
    ``t_k + tau_d``), so a feedthrough ``D`` acts on ``u_{k-1}`` (docs/modeling.md C3).
    With a delay, or with a feedthrough, the state is ``z_k = [x_k, u_{k-1}]``::

        z_{k+1} = [[Phi, Gamma_1], [0, 0]] z_k + [[Gamma_0], [I]] u_k
        y_k     = [C, D] z_k

    (for ``tau_d = 0`` ``Gamma_1 = 0``: the feedthrough's form of
    :meth:`reduced_model.AssumedModesModel.discretize`); with neither the model is
    :func:`reduced_model.zoh_discretize`'s exactly, ``z = x``.

    Parameters
    ----------
    ss : LoopStateSpace
    Ts : float
        Sample time, s.
    delay : float
        ``tau_d``, s, in ``[0, Ts]``.
    input_names, output_names : sequence of str
        Labels; the ``u_{k-1}`` states are named ``"<input>_prev"``.

    Returns
    -------
    model : DiscreteModel
        ``D`` zero; its ``C`` the physical outputs.
    C_measured : ndarray, shape (n_y, n_z)
        The measured outputs on the same state (``[C_m, D_m]`` with the extra block).
    """
    ts = check_time_step("Ts", Ts)
    tau = _time_constant("delay", delay)
    names = {"input_names": tuple(input_names), "output_names": tuple(output_names)}
    n, nu = ss.n_states, ss.n_inputs
    has_feedthrough = bool(np.any(ss.D != 0.0) or np.any(ss.D_measured != 0.0))
    if tau == 0.0 and not has_feedthrough:
        model = zoh_discretize(ss.A, ss.B, ss.C, ss.D, ts, state_names=ss.state_names, **names)
        return model, np.array(ss.C_measured)
    phi, gamma0, gamma1 = zoh_delay_matrices(ss.A, ss.B, ts, tau)
    az = np.zeros((n + nu, n + nu))
    az[:n, :n] = phi
    az[:n, n:] = gamma1
    bz = np.vstack([gamma0, np.eye(nu)])
    cz = np.hstack([ss.C, ss.D])
    labels = names["input_names"] or tuple(f"u{i}" for i in range(nu))
    state_names = (*ss.state_names, *(f"{u}_prev" for u in labels)) if ss.state_names else ()
    model = DiscreteModel(
        az, bz, cz, np.zeros_like(ss.D), ts, state_names=state_names, **names
    )
    return model, np.hstack([ss.C_measured, ss.D_measured])

