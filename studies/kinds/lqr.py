"""An LQR baseline as a controller kind (``controller.kind = "lqr"``), in this module alone.

The unconstrained infinite-horizon law of the MPC's own cost (35): the same scaled output
and move weights, the same steady-state Kalman filter with its v_m disturbance integrator
(offset-free in the hub angle), and the steady-state target of the set point, but no
horizon and no constraints: each step applies the first move of the infinite-horizon
unconstrained optimum (the DARE of :func:`mpc.terminal.terminal_cost`, the controller the
MPC's terminal cost assumes after its horizon; Rawlings, Mayne and Diehl, ch. 2), and the
amplifier limits clip it (the plant would clip it anyway). Against the MPC it shows what
the horizon's constraints buy; against the PI, what a model-based design buys.

Settings (the ``[controller]`` table beside ``kind`` and ``Ts``, shared with the MPC when a
study varies the kind): ``output_weights``, ``move_weights`` and ``tuning``, meaning what
they mean for the MPC (:mod:`studies.kinds.mpc`). The weights, scales and filter come from
:func:`studies.controllers.make_mpc` on the same rig (the one place rig-derived settings
are made); the law is computed once, when the controller is built.

This module is the whole kind: its settings, its controller, its registry entry. Nothing
else in the project names it (the report, the recording and the CLI read the entry).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, ClassVar

import numpy as np
from numpy.typing import ArrayLike

from mpc.errors import InputError
from mpc.record import RecordField
from studies.kinds.mpc import MPCSettings
from studies.registry import ControllerContext, ControllerKind, register_controller
from studies.settings import Settings, param

if TYPE_CHECKING:
    from mpc import LinearMPC

__all__ = ["LQRController", "LQRSettings", "LQRStep"]


@dataclass(frozen=True)
class LQRSettings(Settings):
    """The LQR's settings: the weights and the tuning of the cost it minimises.

    Attributes
    ----------
    output_weights, move_weights : tuple of 2 floats, optional
        W_y and W_du of cost (35) on scaled variables (None: 1 and the tuning's).
    tuning : str, optional
        A name of ``studies.controllers.TUNINGS`` (its move weights and filter); None:
        ``make_mpc``'s default.
    """

    output_weights: tuple[float, float] | None = field(
        default=None, metadata=param("output weights")
    )
    move_weights: tuple[float, float] | None = field(
        default=None, metadata=param("move weights")
    )
    tuning: str | None = field(default=None, metadata=param("MPC tuning"))

    def __post_init__(self) -> None:
        # The same checks as the MPC's keys of the same names (one meaning, one check).
        checked = MPCSettings(
            output_weights=self.output_weights, move_weights=self.move_weights, tuning=self.tuning
        )
        object.__setattr__(self, "output_weights", checked.output_weights)
        object.__setattr__(self, "move_weights", checked.move_weights)


@dataclass(frozen=True)
class LQRStep:
    """Record of one LQR step.

    Attributes
    ----------
    u : ndarray, shape (nu,)
        Applied input, V (after the amplifier limits).
    x_hat : ndarray, shape (n_x,)
        The filter's estimate x_hat(k|k), model states then disturbance.
    saturated : bool
        Whether the law's input was beyond a limit (and clipped).
    """

    u: np.ndarray
    x_hat: np.ndarray
    saturated: bool


class LQRController:
    """The infinite-horizon unconstrained law of an MPC's cost, on that MPC's filter.

    Parameters
    ----------
    mpc : mpc.LinearMPC
        The MPC whose cost (scaled weights), bounds and estimator the law takes; its own
        horizon and QP are not used.

    Raises
    ------
    InputError
        Naming ``controller.kind``, from :func:`mpc.terminal.terminal_cost`: the steady
        state of a set point is not unique (more inputs with an effect than outputs that
        read something, or a transmission zero at z = 1: two actuators on a 1-mode
        predictor), or a move weight is zero. A rig with an actuator but no sensor has a
        unique one since issue 21 (the MPC's cost prices the predicted tip deflection).
    """

    step_record: ClassVar[tuple[RecordField, ...]] = (
        RecordField("x_hat", "x_hat", float, ("n_x_hat",), "state units"),
        RecordField("saturated", "saturated", bool, (), ""),
    )

    def __init__(self, mpc: LinearMPC) -> None:
        from mpc.terminal import terminal_cost

        pb, est = mpc.problem, mpc.estimator
        n = getattr(est, "n_model_states", None)
        if n is None:
            raise InputError("mpc: the LQR needs a Kalman filter with model states")
        try:
            tail = terminal_cost(
                est.A, est.B, est.C, n, pb.output_weights, pb.move_weights, pb.input_scale,
                pb.output_scale,
            )  # fmt: skip
        except InputError as err:  # its steady state is the tail's (not unique: Raises)
            reason = str(err).removeprefix("terminal_weight: ")
            raise InputError(
                f"controller.kind: the LQR law cannot be built on this rig: {reason}"
            ) from None
        self.estimator = est
        self.Ts = float(mpc.Ts)
        self._n = int(n)
        self._gain = np.array(tail.gain)
        self._target_x, self._target_u = np.array(tail.target_x), np.array(tail.target_u)
        self._scale = np.array(pb.input_scale, dtype=float)
        self._lo, self._hi = np.array(pb.u_min, dtype=float), np.array(pb.u_max, dtype=float)
        self._u = np.zeros(self._scale.size)
        self._last: LQRStep | None = None

    def reset(self, u0: ArrayLike | None = None) -> None:
        """Forget the past; start from input ``u0`` (V) or zero."""
        self.estimator.reset()
        self._u = np.zeros(self._scale.size) if u0 is None else np.array(u0, dtype=float)
        self._last = None

    def step(self, y_measured: ArrayLike, reference: ArrayLike) -> np.ndarray:
        """u(k) from y(k) and the set point (its reference at t_k), V."""
        x = self.estimator.correct(np.asarray(y_measured, dtype=float))
        r = np.asarray(reference, dtype=float)
        r = r[0] if r.ndim == 2 else r  # a preview: its first sample
        dr = np.concatenate([x[self._n :], r])
        xi = np.concatenate(
            [x[: self._n] - self._target_x @ dr, (self._u - self._target_u @ dr) / self._scale]
        )
        u = self._u + self._scale * (-self._gain @ xi)
        clipped = np.minimum(np.maximum(u, self._lo), self._hi)
        self.estimator.predict(clipped)
        self._u = clipped
        self._last = LQRStep(clipped.copy(), np.array(x), bool(np.any(clipped != u)))
        return clipped

    @property
    def last(self) -> LQRStep | None:
        """Record of the last step, or None after reset."""
        return self._last


def _build(context: ControllerContext) -> LQRController:
    from studies.controllers import make_mpc

    s: LQRSettings = context.settings
    mpc = make_mpc(
        context.rig,
        context.model.discretize(context.Ts),
        p=1,
        m=1,
        output_weights=s.output_weights,
        move_weights=s.move_weights,
        **({} if s.tuning is None else {"tuning": s.tuning}),
    )
    return LQRController(mpc)


register_controller(
    ControllerKind(
        name="lqr",
        label="LQR",
        title="LQR (infinite horizon, unconstrained)",
        noun="LQR",
        settings=LQRSettings,
        build=_build,
        colour=(148, 103, 189),
        record_bytes=lambda s: 16,  # saturated
        window_record_bytes=lambda s: 200,  # x_hat
    )
)
