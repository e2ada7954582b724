"""The paper's MPC as a controller kind: cost (35) on the predictor's ZOH model, ProxSuite.

Settings (the ``[controller]`` table beside ``kind`` and ``Ts``): the horizons ``p`` (None:
derived by G5's rule, ``studies.mpc_design``) and ``m``, the weights on scaled outputs and
moves (G6; None: the tuning's), and the tuning (``studies.controllers.TUNINGS``; None:
``make_mpc``'s default, docs/controller.md). Built by :func:`studies.controllers.make_mpc`
on the predictor's rig.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from mpc.errors import InputError
from mpc.validation import check_flag, check_integer, check_real, is_real, type_error
from studies.registry import ControllerContext, ControllerKind, register_controller
from studies.settings import Settings, param

if TYPE_CHECKING:
    from mpc import LinearMPC

__all__ = ["MPCSettings"]


def _weights(name: str, value: Any) -> tuple[float, float] | None:
    """None, a number (every entry) or 2 numbers >= 0 -> None or 2 floats."""
    if value is None:
        return None
    items = [value, value] if is_real(value) else value
    bad = InputError(f"{name}: must be a number or 2 numbers >= 0, got {value!r}")
    if not isinstance(items, list | tuple) or len(items) != 2:
        raise bad
    try:
        out = tuple(check_real(name, v) for v in items)
    except InputError:
        raise bad from None
    if min(out) < 0:
        raise InputError(f"{name}: must be >= 0, got {value!r}")
    return out[0], out[1]


@dataclass(frozen=True)
class MPCSettings(Settings):
    """The MPC's settings.

    Attributes
    ----------
    p : int, optional
        Prediction horizon, samples; None (the default): derived by the design procedure
        (G5's rule, ``studies.mpc_design.design_horizon``: 70 on the paper's rig).
    m : int
        Control horizon, samples (the paper: 5; m <= p).
    output_weights, move_weights : tuple of 2 floats, optional
        W_y on the scaled [v_theta, v_oc] and W_du on the scaled [v_m, v_p] moves (None:
        1 and the tuning's move weights; a number in a file is every entry's weight).
    tuning : str, optional
        A name of ``studies.controllers.TUNINGS`` (``"balanced"``, ``"robust"``); None:
        ``make_mpc``'s default.
    scale_to_rig : bool
        Put the motor's move weight and filter noise on the predictor rig's scale (issue
        21, ``studies.mpc_design.move_weight_factor``; default); False: the tuning's values
        unscaled, the design the studies published before issue 21 were run with.
    loop_aware : bool
        Design for the loop the designer believes (``studies.loop_design``: the run's
        ``loop`` table and noise, the predictor rig's amplifiers and sensor input; each
        imperfection as predictor states, move bounds, filter noise and a set point on
        the converter's grid). False (default): the ideal loop's design; on an ideal loop
        both are the same controller.
    assumed_loop : str, optional
        A name of ``studies.loop_design.ASSUMED_LOOPS`` (``"coarse_adc"``): one fixed
        design for a loop the designer does not know, whatever the run's loop (not with
        ``loop_aware``). None (default): none.
    """

    p: int | None = field(default=None, metadata=param("prediction horizon p", "samples"))
    m: int = field(default=5, metadata=param("control horizon m", "samples"))
    output_weights: tuple[float, float] | None = field(
        default=None, metadata=param("output weights")
    )
    move_weights: tuple[float, float] | None = field(
        default=None, metadata=param("move weights")
    )
    tuning: str | None = field(default=None, metadata=param("MPC tuning"))
    scale_to_rig: bool = field(default=True, metadata=param("weights on the rig's scale"))
    loop_aware: bool = field(default=False, metadata=param("loop-aware MPC design"))
    assumed_loop: str | None = field(default=None, metadata=param("assumed loop (fixed design)"))

    def __post_init__(self) -> None:
        p = None if self.p is None else check_integer("p", self.p, minimum=1, type_error=type_error)
        m = check_integer("m", self.m, minimum=1, type_error=type_error)
        if p is not None and m > p:
            raise InputError(f"m: must not exceed controller.p = {p}, got {m}")
        outputs = _weights("output_weights", self.output_weights)
        if outputs == (0.0, 0.0):
            raise InputError("output_weights: at least one must be > 0, got [0, 0]")
        tuning = self.tuning
        if tuning is not None:
            from studies.controllers import TUNINGS  # the one list of tunings

            if not isinstance(tuning, str) or tuning not in TUNINGS:
                raise InputError(f"tuning: must be one of {list(TUNINGS)}, got {tuning!r}")
        put = object.__setattr__
        put(self, "p", p)
        put(self, "m", m)
        put(self, "output_weights", outputs)
        put(self, "move_weights", _weights("move_weights", self.move_weights))
        put(self, "scale_to_rig", check_flag("scale_to_rig", self.scale_to_rig))
        put(self, "loop_aware", check_flag("loop_aware", self.loop_aware))
        if self.assumed_loop is not None:
            from studies.loop_design import ASSUMED_LOOPS  # the one list of assumed loops

            if not isinstance(self.assumed_loop, str) or self.assumed_loop not in ASSUMED_LOOPS:
                raise InputError(
                    f"assumed_loop: must be one of {sorted(ASSUMED_LOOPS)}, got "
                    f"{self.assumed_loop!r}"
                )
            if self.loop_aware:
                raise InputError(
                    f"assumed_loop: a fixed design for an unknown loop, so loop_aware must "
                    f"be false, got assumed_loop = {self.assumed_loop!r} with loop_aware = true"
                )


def _build(context: ControllerContext) -> LinearMPC:
    from studies.controllers import make_mpc
    from studies.loop import LoopOptions
    from studies.loop_design import LoopDesign, assumed_loop_design

    s: MPCSettings = context.settings
    rig, loop = context.rig, None
    if s.loop_aware:
        loop = LoopDesign(context.loop or LoopOptions(), context.model)
    elif s.assumed_loop is not None:  # one fixed design, whatever the run's loop
        rig, loop = assumed_loop_design(s.assumed_loop, rig, context.model)
    return make_mpc(
        rig,
        context.model.discretize(context.Ts),
        p=s.p,
        m=s.m,
        output_weights=s.output_weights,
        move_weights=s.move_weights,
        set_point=context.set_point,
        scale_to_rig=s.scale_to_rig,
        **({} if s.tuning is None else {"tuning": s.tuning}),
        loop=loop,
    )


def _designed(s: MPCSettings, context: ControllerContext) -> str:
    """The design as built on the run's rig (issue 21): the tuning, then what the MPC
    actually uses (``make_mpc``'s ``design``: the derived p, the move weights on the rig's
    scale, the terminal weight it kept, 0 where the tail is not well defined, and why)."""
    from studies.controllers import DEFAULT_TUNING

    name = s.tuning or DEFAULT_TUNING
    default = "" if s.tuning else " (the default)"
    design = _build(context).design  # type: ignore[attr-defined]
    return f"tuning '{name}'{default}: {design.text()}"


def _design(s: MPCSettings) -> str:
    """The design the report lists (issue 20 item 7) from the settings alone: the tuning
    and its weights (:func:`_designed` gives the ones the built MPC uses)."""
    from studies.controllers import DEFAULT_TUNING, TUNINGS

    name = s.tuning or DEFAULT_TUNING
    default = "" if s.tuning else " (the default)"
    tuning = TUNINGS[name]
    outputs = s.output_weights or (1.0, 1.0)
    moves = s.move_weights or tuning.move_weights

    def listed(values: tuple[float, ...]) -> str:
        return "[" + ", ".join(f"{v:g}" for v in values) + "]"

    own_moves = "" if s.move_weights else " (the tuning's)"
    return (
        f"tuning '{name}'{default}: output weights {listed(outputs)}, move weights "
        f"{listed(moves)}{own_moves}, terminal weight {tuning.terminal_weight:g}"
        + (", loop-aware (delay, amplifiers, sensor, quantization)" if s.loop_aware else "")
        + (f", designed for the assumed loop '{s.assumed_loop}'" if s.assumed_loop else "")
    )


def _build_bytes(s: MPCSettings, n_modes: int) -> int:
    """Memory of building the MPC: its condensed QP on the predictor's state (the rigid
    hub and ``n_modes`` modes, positions and rates, and the estimator's disturbance
    states, one per input and output at most)."""
    from fem_plant.rig import INPUT_NAMES, OUTPUT_NAMES
    from mpc.condensed import condensed_qp_bytes

    nu, ny = len(INPUT_NAMES), len(OUTPUT_NAMES)
    # loop-aware: at most a lag and a delay state per input and the sensor's high-pass
    extra = 2 * nu + 1 if s.loop_aware else 0
    return condensed_qp_bytes(_p_bound(s), s.m, nu, ny, 2 * (n_modes + 1) + nu + ny + extra)


#: The horizon the memory estimates assume when p is derived (``MPCSettings.p = None``),
#: samples: the derived one is at most ``studies.mpc_design.MAX_DERIVED_P``.
def _p_bound(s: MPCSettings) -> int:
    from studies.mpc_design import MAX_DERIVED_P

    return MAX_DERIVED_P if s.p is None else s.p


register_controller(
    ControllerKind(
        name="mpc",
        label="MPC",
        title="MPC",
        noun="MPC",
        settings=MPCSettings,
        build=_build,
        summary=lambda s: f"p = {'derived' if s.p is None else s.p}, m = {s.m}",
        preview=lambda s: s.p,
        predictions=True,
        colour=(31, 119, 180),
        # Iterations, timings, solved and the status text (an object, then 13 characters).
        record_bytes=lambda s: 100,
        # Its predicted outputs and planned inputs over the horizon, and its estimate.
        window_record_bytes=lambda s: 32 * _p_bound(s) + 200,
        build_bytes=_build_bytes,
        design=_design,
        designed=_designed,
    )
)
