"""The loop-aware MPC design: the loop's known imperfections in the predictor and filter.

:func:`studies.controllers.make_mpc` designs on an ideal loop unless it is given a
:class:`LoopDesign` (``make_mpc(..., loop=LoopDesign(options, model))``; the MPC kind's
setting ``controller.loop_aware``). Then every imperfection the designer believes in, read
from the designer's rig (the ``rig`` of ``make_mpc``: the predictor's rig, never the
truth's) and the run's loop description (a :class:`studies.loop.LoopOptions`), enters the
design by one rule each (docs/controller.md, "The loop-aware design"):

``"delay"`` (docs/modeling.md I1)
    The computational delay ``tau_d`` in the predictor as input-delay states: the exact
    ZOH discretization with a fractional delay, ``x+ = Phi x + Gamma_1 u_{k-1} +
    Gamma_0 u_k``, one block of states holding ``u_{k-1}``
    (:func:`reduced_model.loop_states.discretize_delayed`).
``"amplifier"`` (I3)
    The amplifiers' small-signal time constants as first-order lag states in the
    predictor (:func:`reduced_model.loop_states.add_input_lags`), their slew rates as
    move bounds ``|du_i| <= S_i Ts`` (a plan the amplifier can follow stays linear).
``"sensor"`` (I7)
    The sensor's high-pass (input resistance R into the film's C_c, ``tau = R C_c``) in
    the filter's model of v_oc (:func:`reduced_model.loop_states.add_output_high_pass`);
    the cost keeps weighing the film's own v_oc.
``"noise"`` (I2)
    The filter's measurement noise inflated by the converters' quantization,
    ``sigma_j^2 + step_j^2 / 12`` (the RMS of a uniform rounding error), and by the loop's
    white noise ``noise_std`` (both added in quadrature), on every channel in proportion:
    each channel's sigma times the largest of the channels' factors (so a coarse encoder
    slows the whole filter instead of shifting its trust onto the sensor film).
``"integrator"`` (I2, with ``"noise"``)
    The filter's disturbance integrator (on v_m) slowed by the same factor: its driving
    noise divided by the largest inflation factor. With the measurement noise alone
    inflated the integrator still chases the encoder's levels, and a hub held by
    friction is left in a slow quantization and stick-slip cycle (docs/controller.md).
``"set_point"`` (I2)
    The reference of each output read through a converter tracked on the converter's
    levels (``LinearMPC(reference_grid=...)``), and an encoder in counts (issue 20) on
    whole counts: between two levels the measurement never equals the set point, and the
    filter's integrator hunts between them.

With every imperfection off (ideal loop and ideal amplifiers, an infinite R, no
quantizers, no noise) nothing is added and the controller is exactly the ideal design.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np

from fem_plant.errors import InputError, InputTypeError
from fem_plant.rig import EncoderSpec, RigSpec
from reduced_model.loop_states import (
    LoopStateSpace,
    add_input_lags,
    add_output_high_pass,
    discretize_delayed,
)
from studies.loop import ENCODER_QUANTIZER, SENSOR_OUTPUT, LoopOptions, Quantizer

__all__ = [
    "ASSUMED_LOOPS",
    "LOOP_RULES",
    "NOISE_RULES",
    "AssumedLoop",
    "LoopDesign",
    "assumed_loop_design",
    "loop_design_settings",
]

#: The rules of the loop-aware design, in the order they are applied (module docstring).
LOOP_RULES = ("delay", "amplifier", "sensor", "noise", "integrator", "set_point")
#: How the ``"noise"`` rule spreads the inflation over the channels (:class:`LoopDesign`).
NOISE_RULES = ("proportional", "per_channel")


@dataclass(frozen=True, eq=False)
class LoopDesign:
    """What the designer believes of the loop, and which rules the design applies.

    Attributes
    ----------
    options : LoopOptions
        The loop the designer believes: delay (s), white noise (V, per output) and the
        converters (by output name).
    model : object
        The continuous predictor the discrete one was made from (an
        :class:`reduced_model.AssumedModesModel`: ``state_space(outputs)``,
        ``state_names``); the delay, the lags and the high-pass are added to it before
        discretization. Needed only when one of them is on.
    rules : tuple of str
        The rules applied, a subset of :data:`LOOP_RULES` (default all).
    noise : str
        How ``"noise"`` inflates the filter's measurement noise: ``"proportional"``
        (default) every channel's sigma by the same factor, the largest of the channels'
        ``sqrt(sigma_j^2 + step_j^2 / 12 + n_j^2) / sigma_j``; ``"per_channel"`` each
        channel by its own quantization and noise alone.
    """

    options: LoopOptions
    model: Any = None
    rules: tuple[str, ...] = LOOP_RULES
    noise: str = "proportional"

    def __post_init__(self) -> None:
        if not isinstance(self.options, LoopOptions):
            raise InputTypeError(
                f"options: expected a LoopOptions, got {type(self.options).__name__}"
            )
        rules = self.rules
        if isinstance(rules, str) or not isinstance(rules, Iterable):
            raise InputError(f"rules: expected a sequence of names of {LOOP_RULES}, got {rules!r}")
        rules = tuple(rules)
        unknown = [r for r in rules if r not in LOOP_RULES]
        if unknown:
            raise InputError(f"rules: unknown {unknown}; expected names of {list(LOOP_RULES)}")
        object.__setattr__(self, "rules", tuple(r for r in LOOP_RULES if r in rules))
        if self.noise not in NOISE_RULES:
            raise InputError(f"noise: expected one of {list(NOISE_RULES)}, got {self.noise!r}")
        if self.model is not None and not hasattr(self.model, "state_space"):
            raise InputTypeError(
                f"model: expected the continuous predictor (an AssumedModesModel), got "
                f"{type(self.model).__name__}"
            )


def _sensor_time_constant(rig: RigSpec) -> float:
    """``R C_c`` of the designer's sensor film, s (inf: the ideal measurement, or none)."""
    sensor = rig.sensor
    if sensor is None or not math.isfinite(sensor.input_resistance):
        return math.inf
    return float(sensor.input_resistance * sensor.capacitance)


def _padded(values: np.ndarray, n: int, fill: float) -> np.ndarray:
    """The (v_m, v_p) amplifier values, then ``fill`` for every array actuator (issue 20:
    the arrays' drives are ideal in both plants)."""
    out = np.full(n, fill)
    out[: min(n, values.size)] = values[: min(n, values.size)]
    return out


def _levels(q: Quantizer) -> tuple[float, float]:
    """(step, origin) of a converter's levels, V."""
    return q.step, (q.lower if math.isfinite(q.lower) else 0.0)


def loop_design_settings(
    design: LoopDesign, rig: RigSpec, model: Any, derived: dict[str, Any]
) -> tuple[Any, dict[str, Any]]:
    """Apply ``design`` to a controller designed on an ideal loop.

    Parameters
    ----------
    design : LoopDesign
    rig : RigSpec
        What the designer believes the rig is (amplifier dynamics, sensor electronics,
        encoders in counts).
    model : DiscreteModel
        The ideal loop's discrete predictor (Ts its sample time).
    derived : dict
        :func:`studies.controllers.make_mpc`'s rig-derived settings (``u_min``, ``u_max``,
        ``input_scale``, ``output_scale``, ``estimator_options``), not changed.

    Returns
    -------
    model : DiscreteModel
        The predictor with the loop's states (``model`` itself when none is added).
    derived : dict
        A copy of ``derived`` with the loop's settings: ``du_min``, ``du_max`` (V per
        sample), ``reference_grid``, and in ``estimator_options`` the inflated
        ``measurement_noise_std`` and the ``measurement_matrix`` of a high-pass.

    Raises
    ------
    InputError
        Naming ``loop.delay`` beyond Ts, or ``model`` when the continuous predictor is
        needed and not given.
    """
    if not isinstance(design, LoopDesign):
        raise InputTypeError(f"loop: expected a LoopDesign, got {type(design).__name__}")
    opts, rules = design.options, design.rules
    Ts = float(model.Ts)
    n_u = int(np.asarray(model.B).shape[1])
    outputs = tuple(getattr(model, "output_names", ()) or rig.output_names)
    out = dict(derived)
    est = dict(out.pop("estimator_options"))

    delay = opts.delay if "delay" in rules else 0.0
    if delay > Ts * (1.0 + 1e-9):
        raise InputError(f"loop.delay: must be in [0, Ts = {Ts!r} s], got {opts.delay!r} s")
    delay = min(delay, Ts)
    amp = rig.amplifier
    lags = _padded(amp.time_constants, n_u, 0.0) if "amplifier" in rules else np.zeros(n_u)
    tau_s = _sensor_time_constant(rig) if "sensor" in rules else math.inf
    if delay > 0.0 or np.any(lags > 0.0) or math.isfinite(tau_s):
        if design.model is None:
            raise InputError(
                "model: the loop-aware design needs the continuous predictor "
                "(LoopDesign(options, model)) to add the delay, lag or high-pass states"
            )
        a, b, c, d = design.model.state_space(outputs)
        n_x = int(np.asarray(model.A).shape[0])
        if n_x not in (a.shape[0], a.shape[0] + n_u):  # the feedthrough's u_{k-1} (C3)
            raise InputError(
                f"model: the continuous predictor of the LoopDesign has {a.shape[0]} states, "
                f"the discrete one {n_x}: they must be the same model"
            )
        ss = LoopStateSpace(a, b, c, d, state_names=tuple(design.model.state_names))
        if math.isfinite(tau_s) and SENSOR_OUTPUT in outputs:
            # I7: the film's charge read through R: m = tau s / (1 + tau s) v_oc
            ss = add_output_high_pass(ss, outputs.index(SENSOR_OUTPUT), tau_s, "v_oc_lowpass")
        # I3: the amplifiers' small-signal lag (their slew below, as move bounds)
        ss = add_input_lags(ss, lags, rig.input_names)
        # I1: u_k acts from t_k + tau_d (the feedthrough, if any, on u_{k-1}: C3)
        model, c_measured = discretize_delayed(
            ss, Ts, delay, input_names=rig.input_names, output_names=outputs
        )
        if not np.array_equal(c_measured, model.C):
            est["measurement_matrix"] = c_measured

    if "amplifier" in rules:
        slew = _padded(amp.slew_rates, n_u, math.inf)
        if np.any(np.isfinite(slew)):
            # I3: a move the amplifier can make within the sample (|du| <= S Ts)
            out["du_min"] = -slew * Ts
            out["du_max"] = slew * Ts

    quantizers: dict[str, Quantizer] = dict(opts.quantizers)
    for sensor in rig.sensors:  # an encoder in counts is read in whole counts (issue 20)
        if isinstance(sensor, EncoderSpec) and sensor.name in outputs:
            quantizers.setdefault(sensor.name, ENCODER_QUANTIZER)
    if "noise" in rules:
        sigma = np.array(est["measurement_noise_std"], dtype=float)
        extra = np.zeros(sigma.size)
        if opts.noise_std is not None and len(opts.noise_std) == sigma.size:
            extra += np.square(opts.noise_std)
        for j, name in enumerate(outputs):
            if name in opts.quantizers:  # I2: a uniform rounding error, RMS step / sqrt(12)
                extra[j] += opts.quantizers[name].step ** 2 / 12.0
        if np.any(extra > 0.0):
            # (an encoder in counts has its quantization's floor already, issue 20)
            inflated = np.sqrt(sigma**2 + extra)
            factor = float(np.max(inflated / sigma))
            if design.noise == "proportional":
                # every channel by the largest factor: the filter's balance between the
                # channels stays the ideal design's, its bandwidth falls (docs/controller.md)
                inflated = sigma * factor
            est["measurement_noise_std"] = inflated
            if "integrator" in rules:
                # the disturbance integrator's noise divided by the same factor: it must
                # not chase the converter's levels (a quantization and stick-slip cycle)
                est["input_disturbance_noise_std"] = (
                    np.asarray(est["input_disturbance_noise_std"], dtype=float) / factor
                )
    if "set_point" in rules and quantizers:
        out["reference_grid"] = [
            _levels(quantizers[name]) if name in quantizers else None for name in outputs
        ]
    out["estimator_options"] = est
    return model, out


@dataclass(frozen=True, eq=False)
class AssumedLoop:
    """A fixed loop a designer assumes when the real one is unknown (one design for all).

    Attributes
    ----------
    options : LoopOptions
        The assumed delay, noise and converters.
    amplifier : dict
        Assumed amplifier dynamics (``RigSpec.amplifier`` fields: time constants in s, slew
        rates in V/s) put into the designer's rig; empty: the rig's own.
    rules : tuple of str
        The :data:`LOOP_RULES` applied to the assumption.
    description : str
        What it assumes, for reports.
    """

    options: LoopOptions
    amplifier: dict[str, float]
    rules: tuple[str, ...]
    description: str


#: The fixed designs of docs/controller.md ("A robust alternative"), by name:
#:
#: * ``"coarse_adc"``: 12-bit converters on both channels (the encoder over +-10 V, the
#:   sensor over +-0.1 V, the coarsest of the imperfections study's plausible range, I2),
#:   with the ``"noise"`` and ``"integrator"`` rules only: no delay, amplifier or
#:   high-pass states and no set point on a grid (an assumed grid that is not the real
#:   converter's would put the set point off it). Chosen among three candidates on the
#:   study's 48 all-on draws (seed 14): this 48 OK; with a 5 ms delay and the typical
#:   amplifiers (1 ms, 1e4 V/s) assumed too 47; 14-bit converters 45.
ASSUMED_LOOPS: dict[str, AssumedLoop] = {
    "coarse_adc": AssumedLoop(
        options=LoopOptions(
            quantizers={
                "v_theta": Quantizer.from_bits(12, -10.0, 10.0),
                "v_oc": Quantizer.from_bits(12, -0.1, 0.1),
            }
        ),
        amplifier={},
        rules=("noise", "integrator"),
        description="12-bit converters assumed on both channels (noise and integrator rules)",
    )
}


def assumed_loop_design(name: str, rig: RigSpec, model: Any) -> tuple[RigSpec, LoopDesign]:
    """The designer's rig and :class:`LoopDesign` of the assumed loop ``name``.

    Raises
    ------
    InputError
        Naming ``assumed_loop`` for an unknown name.
    """
    entry = ASSUMED_LOOPS.get(name) if isinstance(name, str) else None
    if entry is None:
        raise InputError(f"assumed_loop: expected one of {sorted(ASSUMED_LOOPS)}, got {name!r}")
    believed = rig.replace(amplifier=dict(entry.amplifier)) if entry.amplifier else rig
    return believed, LoopDesign(entry.options, model, rules=entry.rules)
