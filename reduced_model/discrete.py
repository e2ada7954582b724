"""Discrete-time linear models and their exact zero-order-hold discretization."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from fem_plant.errors import InputError
from mpc.validation import check_time

__all__ = ["DiscreteModel", "check_time_step", "zoh_discretize", "zoh_matrices"]


def check_time_step(name: str, value: object) -> float:
    """``value`` as a float if it is a positive finite time in s; else InputError naming it
    (:func:`mpc.validation.check_time`)."""
    return check_time(name, value)


def _as_matrix(name: str, value: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    arr = np.array(value, dtype=float)  # a copy: the model never aliases caller data
    if arr.shape != shape:
        raise InputError(f"{name} must have shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name} must be finite")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class DiscreteModel:
    """``x[k+1] = A x[k] + B u[k]``, ``y[k] = C x[k] + D u[k]``, sample time Ts.

    Validated at construction: A square (n, n), B (n, n_u), C (n_y, n), D (n_y, n_u),
    all finite; Ts positive. Arrays are stored read-only.

    Attributes
    ----------
    A, B, C, D : ndarray
        The matrices (shapes above).
    Ts : float
        Sample time, s.
    state_names, input_names, output_names : tuple of str
        Labels (empty tuples allowed; otherwise one per state, input, output).
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    Ts: float
    state_names: tuple[str, ...] = ()
    input_names: tuple[str, ...] = ()
    output_names: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        a = np.asarray(self.A)
        if a.ndim != 2 or a.shape[0] != a.shape[1]:
            raise InputError(f"A must be a square 2-D array, got shape {a.shape}")
        n = a.shape[0]
        b = np.asarray(self.B)
        c = np.asarray(self.C)
        if b.ndim != 2:
            raise InputError(f"B must be 2-D with {n} rows, got shape {b.shape}")
        if c.ndim != 2:
            raise InputError(f"C must be 2-D with {n} columns, got shape {c.shape}")
        n_u, n_y = b.shape[1], c.shape[0]
        object.__setattr__(self, "A", _as_matrix("A", a, (n, n)))
        object.__setattr__(self, "B", _as_matrix("B", b, (n, n_u)))
        object.__setattr__(self, "C", _as_matrix("C", c, (n_y, n)))
        object.__setattr__(self, "D", _as_matrix("D", self.D, (n_y, n_u)))
        object.__setattr__(self, "Ts", check_time_step("Ts", self.Ts))
        for label, names, size in (
            ("state_names", self.state_names, n),
            ("input_names", self.input_names, n_u),
            ("output_names", self.output_names, n_y),
        ):
            names = tuple(names)
            if names and len(names) != size:
                raise InputError(f"{label} must have {size} entries, got {len(names)}")
            object.__setattr__(self, label, names)

    @property
    def n_states(self) -> int:
        """Number of states n."""
        return self.A.shape[0]

    @property
    def n_inputs(self) -> int:
        """Number of inputs n_u."""
        return self.B.shape[1]

    @property
    def n_outputs(self) -> int:
        """Number of outputs n_y."""
        return self.C.shape[0]


def zoh_matrices(a: np.ndarray, b: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact ZOH discretization of ``x' = a x + b u`` over ``dt`` (s).

    One matrix exponential of the block matrix ``[[a, b], [0, 0]] dt`` gives
    ``[[e^(a dt), int_0^dt e^(a s) ds b], [0, I]]`` (Van Loan).

    Returns
    -------
    ad : ndarray, shape (n, n)
    bd : ndarray, shape (n, n_u)
    """
    n, n_u = b.shape
    block = np.zeros((n + n_u, n + n_u))
    block[:n, :n] = a * dt
    block[:n, n:] = b * dt
    phi = scipy.linalg.expm(block)
    return phi[:n, :n], phi[:n, n:]


def zoh_discretize(
    a: np.ndarray,
    b: np.ndarray,
    c: np.ndarray,
    d: np.ndarray,
    Ts: float,
    **names: tuple[str, ...],
) -> DiscreteModel:
    """Exact zero-order-hold discretization of a continuous (A, B, C, D).

    Parameters
    ----------
    a, b, c, d : ndarray
        Continuous state space, shapes (n, n), (n, n_u), (n_y, n), (n_y, n_u).
    Ts : float
        Sample time, s (> 0).
    **names
        ``state_names``, ``input_names``, ``output_names`` passed to the model.
    """
    ts = check_time_step("Ts", Ts)
    ad, bd = zoh_matrices(np.asarray(a, float), np.asarray(b, float), ts)
    return DiscreteModel(ad, bd, c, d, ts, **names)
