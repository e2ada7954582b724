"""Private validation helpers shared by the :mod:`mpc` modules."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mpc.errors import MPCError

FloatArray = NDArray[np.float64]


def as_matrix(name: str, value: ArrayLike, shape: tuple[int | None, int | None]) -> FloatArray:
    """Return ``value`` as a finite 2-D float array of the given shape (None: any size)."""
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise MPCError(f"{name}: cannot be read as a float matrix ({exc})") from exc
    if arr.ndim != 2:
        raise MPCError(f"{name}: expected a 2-D array of shape {_fmt(shape)}, got ndim={arr.ndim}")
    for got, want in zip(arr.shape, shape, strict=True):
        if want is not None and got != want:
            raise MPCError(f"{name}: expected shape {_fmt(shape)}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise MPCError(f"{name}: contains NaN or inf")
    return arr


def as_vector(
    name: str,
    value: ArrayLike,
    size: int,
    *,
    allow_inf: bool = False,
    nonnegative: bool = False,
    positive: bool = False,
) -> FloatArray:
    """Return ``value`` as a float vector of length ``size``; a scalar is broadcast."""
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise MPCError(f"{name}: cannot be read as a float vector ({exc})") from exc
    if arr.ndim == 0:
        arr = np.full(size, float(arr))
    if arr.ndim != 1 or arr.shape[0] != size:
        raise MPCError(f"{name}: expected shape ({size},) or a scalar, got {arr.shape}")
    if np.any(np.isnan(arr)):
        raise MPCError(f"{name}: contains NaN")
    if not allow_inf and not np.all(np.isfinite(arr)):
        raise MPCError(f"{name}: contains inf")
    if nonnegative and np.any(arr < 0.0):
        raise MPCError(f"{name}: must be >= 0, got {arr.tolist()}")
    if positive and np.any(arr <= 0.0):
        raise MPCError(f"{name}: must be > 0, got {arr.tolist()}")
    arr.setflags(write=False)
    return arr


def as_positive_int(name: str, value: Any) -> int:
    """Return ``value`` as an int >= 1."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise MPCError(f"{name}: expected a positive int, got {value!r}")
    if value < 1:
        raise MPCError(f"{name}: expected a positive int, got {value}")
    return int(value)


def as_positive_float(name: str, value: Any) -> float:
    """Return ``value`` as a finite float > 0."""
    try:
        out = float(value)
    except (TypeError, ValueError) as exc:
        raise MPCError(f"{name}: expected a positive float, got {value!r}") from exc
    if not np.isfinite(out) or out <= 0.0:
        raise MPCError(f"{name}: expected a finite float > 0, got {value!r}")
    return out


def as_nonnegative_float(name: str, value: Any) -> float:
    """Return ``value`` (an int or float, not a bool or a string) as a finite float >= 0."""
    number = isinstance(value, int | float | np.integer | np.floating) and not isinstance(
        value, bool
    )
    if not number or not np.isfinite(value) or value < 0.0:
        raise MPCError(f"{name}: expected a finite number >= 0, got {value!r}")
    return float(value)


def frozen(arr: FloatArray) -> FloatArray:
    """Mark ``arr`` read-only and return it."""
    arr.setflags(write=False)
    return arr


def _fmt(shape: Sequence[int | None]) -> str:
    return "(" + ", ".join("*" if s is None else str(s) for s in shape) + ")"
