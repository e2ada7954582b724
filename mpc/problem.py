"""The MPC problem description: a frozen, validated dataclass, separate from the solver.

:class:`MPCProblem` holds what the cost (35) and the constraints need; it knows nothing of
ProxSuite. :class:`mpc.LinearMPC` builds its QP workspace from one.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from mpc import defaults
from mpc.errors import MPCError
from mpc.validation import (
    FloatArray,
    as_nonnegative_float,
    as_positive_float,
    as_positive_int,
    as_vector,
)

__all__ = ["MPCProblem"]


@dataclass(frozen=True, eq=False)
class MPCProblem:
    """Horizons, weights, bounds and scale factors of the linear MPC (cost (35)).

    The cost over the scaled variables ``u_s = u / input_scale`` and
    ``y_s = y / output_scale`` is

    ``J = sum_{i=1..p} |W_y (y_s(k+i) - r_s(k+i))|^2 + sum_{j=0..m-1} |W_du du_s(k+j)|^2
    + sum_{j=0..p-1} |W_u (u_s(k+j) - u_target_s)|^2 + soft_weight (eps^2 + eps)``

    with ``du(k+j) = u(k+j) - u(k+j-1)`` and blocking ``u(k+j) = u(k+m-1)`` for ``j >= m``
    (so the moves after m are zero). Weights are the diagonal entries of W (squared in
    J, as in (35) and MATLAB). All arrays are read-only after construction; build a
    variant with :meth:`replace`, which validates again.

    Parameters
    ----------
    nu, ny : int
        Number of inputs and outputs of the prediction model.
    Ts : float
        Sample time, s (G5: 0.01 s for the paper's problem).
    p, m : int
        Prediction horizon and control horizon, steps, ``1 <= m <= p``. Default 70, 5
        (the paper).
    output_weights : array_like, shape (ny,)
        Diagonal of W_y on scaled outputs, >= 0, dimensionless. Default 1 (the paper).
    move_weights : array_like, shape (nu,)
        Diagonal of W_du on scaled moves, >= 0. Default :data:`mpc.defaults.MOVE_WEIGHT`.
    input_weights : array_like, shape (nu,)
        Diagonal of W_u on scaled inputs, >= 0. Default 0 (MATLAB's default).
    input_target : array_like, shape (nu,)
        Input value the input weights pull towards, V. Default 0.
    u_min, u_max : array_like, shape (nu,)
        Hard input bounds, V; -inf / +inf allowed. Default none (the rig's amplifier
        limits come from ``studies.controllers.make_mpc``).
    du_min, du_max : array_like, shape (nu,)
        Hard rate bounds on each move, V per sample; default -inf, +inf (none).
    y_min, y_max : array_like, shape (ny,)
        Soft output bounds, V (same units as y); default -inf, +inf (none).
    input_scale : array_like, shape (nu,)
        Input scale factors, V, > 0. Default 1 (MATLAB's).
    output_scale : array_like, shape (ny,)
        Output scale factors, V, > 0. Default 1.
    soft_weight : float
        Penalty on the slack of the soft output bounds, > 0 (scaled units).
    terminal_weight : float
        Factor on the infinite-horizon tail of cost (35) added at step p
        (:mod:`mpc.terminal`), >= 0. Default 0: the paper's cost, which stops at p.

    Raises
    ------
    MPCError
        Naming the argument, for wrong shapes, NaN, negative weights, non-positive scales,
        ``m > p``, ``u_min > u_max`` and the like.
    """

    nu: int
    ny: int
    Ts: float
    p: int = defaults.HORIZON_P
    m: int = defaults.HORIZON_M
    output_weights: FloatArray = None  # type: ignore[assignment]
    move_weights: FloatArray = None  # type: ignore[assignment]
    input_weights: FloatArray = None  # type: ignore[assignment]
    input_target: FloatArray = None  # type: ignore[assignment]
    u_min: FloatArray = None  # type: ignore[assignment]
    u_max: FloatArray = None  # type: ignore[assignment]
    du_min: FloatArray = None  # type: ignore[assignment]
    du_max: FloatArray = None  # type: ignore[assignment]
    y_min: FloatArray = None  # type: ignore[assignment]
    y_max: FloatArray = None  # type: ignore[assignment]
    input_scale: FloatArray = None  # type: ignore[assignment]
    output_scale: FloatArray = None  # type: ignore[assignment]
    soft_weight: float = defaults.SOFT_WEIGHT
    terminal_weight: float = 0.0

    def __post_init__(self) -> None:
        nu = as_positive_int("nu", self.nu)
        ny = as_positive_int("ny", self.ny)
        set_ = object.__setattr__
        set_(self, "Ts", as_positive_float("Ts", self.Ts))
        p = as_positive_int("p", self.p)
        m = as_positive_int("m", self.m)
        if m > p:
            raise MPCError(f"m: the control horizon must not exceed p = {p}, got m = {m}")
        set_(self, "p", p)
        set_(self, "m", m)

        def vec(
            name: str,
            default: float,
            size: int,
            *,
            allow_inf: bool = False,
            nonnegative: bool = False,
            positive: bool = False,
        ) -> FloatArray:
            value = getattr(self, name)
            return as_vector(
                name,
                default if value is None else value,
                size,
                allow_inf=allow_inf,
                nonnegative=nonnegative,
                positive=positive,
            )

        set_(
            self,
            "output_weights",
            vec("output_weights", defaults.OUTPUT_WEIGHT, ny, nonnegative=True),
        )
        set_(self, "move_weights", vec("move_weights", defaults.MOVE_WEIGHT, nu, nonnegative=True))
        set_(self, "input_weights", vec("input_weights", 0.0, nu, nonnegative=True))
        set_(self, "input_target", vec("input_target", 0.0, nu))
        set_(self, "u_min", vec("u_min", -np.inf, nu, allow_inf=True))
        set_(self, "u_max", vec("u_max", np.inf, nu, allow_inf=True))
        set_(self, "du_min", vec("du_min", -np.inf, nu, allow_inf=True))
        set_(self, "du_max", vec("du_max", np.inf, nu, allow_inf=True))
        set_(self, "y_min", vec("y_min", -np.inf, ny, allow_inf=True))
        set_(self, "y_max", vec("y_max", np.inf, ny, allow_inf=True))
        set_(self, "input_scale", vec("input_scale", 1.0, nu, positive=True))
        set_(self, "output_scale", vec("output_scale", 1.0, ny, positive=True))
        set_(self, "soft_weight", as_positive_float("soft_weight", self.soft_weight))
        set_(self, "terminal_weight", as_nonnegative_float("terminal_weight", self.terminal_weight))
        for lo, hi in (("u_min", "u_max"), ("du_min", "du_max"), ("y_min", "y_max")):
            a, b = getattr(self, lo), getattr(self, hi)
            if np.any(a > b):
                raise MPCError(f"{lo}: must be <= {hi}, got {lo}={a.tolist()}, {hi}={b.tolist()}")
        if np.any(self.u_min == np.inf) or np.any(self.u_max == -np.inf):
            raise MPCError("u_min: u_min = +inf or u_max = -inf leaves no admissible input")
        if np.any(self.du_min > 0.0) or np.any(self.du_max < 0.0):
            raise MPCError("du_min: the rate bounds must admit a zero move (du_min <= 0 <= du_max)")
        if not np.any(self.output_weights > 0.0):
            raise MPCError("output_weights: at least one output weight must be > 0")

    @property
    def has_rate_bounds(self) -> bool:
        """True if any rate bound is finite."""
        return bool(np.any(np.isfinite(self.du_min)) or np.any(np.isfinite(self.du_max)))

    @property
    def has_output_bounds(self) -> bool:
        """True if any output bound is finite (the QP then carries one slack variable)."""
        return bool(np.any(np.isfinite(self.y_min)) or np.any(np.isfinite(self.y_max)))

    def replace(self, **changes: object) -> MPCProblem:
        """Return a validated copy with ``changes`` applied."""
        return dataclasses.replace(self, **changes)  # type: ignore[arg-type]
