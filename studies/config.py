"""The configuration of one closed-loop run: its keys, defaults, and normal form.

A configuration is a nested dict of plain values (JSON and TOML types only), so it is
picklable, hashable as text and readable by anyone. Every study builds its runs from one
(:mod:`studies.build`): the paper job (:mod:`studies.paper`) and each case of a mismatch
study (:mod:`studies.mismatch`). Keys and defaults (:data:`DEFAULT_CONFIG`):

* ``plant``: ``"fem"`` (the Exudyn truth) or ``"reduced"`` (the paper's linear N-mode
  process with ``process_modes`` modes); ``fem_elements``: the FEM mesh (default the
  plant's, 16).
* ``truth``: the truth's rig, as a (partial) :meth:`RigSpec.to_dict` table of changes to
  :meth:`RigSpec.paper`.
* ``predictor``: the MPC's model: ``n_modes``, ``coupling`` (E1), ``damping`` (G7),
  ``static_correction`` (the truncated modes' static response as a feedthrough, S1 of
  docs/modeling.md; default false, the paper's model), ``tip_mass`` (kg, the payload the
  designer assumes: default 0, so a payload on the truth is unknown to the controller),
  ``film_mechanics`` (the predictor's model includes the films' mass and stiffness, I6 of
  docs/modeling.md; default false: the paper's massless films, G3, whatever the truth has)
  and ``errors``: relative errors of predictor parameters against the truth,
  ``value_predictor = value_truth * (1 + error)``, names in :data:`PARAMETER_ERRORS`.
* ``controller``: ``kind`` (``"mpc"`` or ``"pi"``), ``Ts`` (s), ``p``, ``m``,
  ``output_weights`` and ``move_weights`` (None: the controller's defaults; a number is
  every entry's weight), ``tuning`` (the MPC's, a name of ``studies.controllers.TUNINGS``:
  ``"balanced"`` or ``"robust"``; None: ``make_mpc``'s default, docs/controller.md).
* ``manoeuvre``: ``set_point_deg``, ``duration`` (s, a whole number of samples),
  ``move_time`` (s; 0 is a set-point step, > 0 a quintic reference from 0 to the set point
  over that time, previewed by the MPC), ``noise_std`` ([v_theta, v_oc] white measurement
  noise, V), ``seed``.
* ``loop``: the sampled loop's imperfections (:mod:`studies.loop`, docs/modeling.md I1,
  I2), each off by default: ``delay`` (s, the computational delay tau_d in [0, Ts]);
  ``v_theta_bits`` and ``v_oc_bits`` (0: exact; N in 1..32: an ideal N-bit ADC on that
  channel) over ``v_theta_range`` and ``v_oc_range`` ([lower, upper] in V, the converter's
  input range: default +-10 V, a common data-acquisition range; the step is
  ``(upper - lower) / 2^N``). The white noise stays ``manoeuvre.noise_std``. The sensor
  electronics (I7) are the rig's: ``truth.sensor.input_resistance``.

:func:`normalise_config` checks every key and returns the *normal form*: every key present
(defaults filled in, the truth rig complete, every parameter error listed, 0 when not
given), real-valued keys as floats (so ``0`` and ``0.0`` are the same value, and ``-0.0``
is ``0.0``), weights as lists of floats. Two configurations describe the same run exactly
when their normal forms are equal; :func:`config_id` hashes the normal form, and a case's
identity in a study is that hash. Keys a run does not use still count (``fem_elements`` of
a reduced-plant case, ``p`` of a PI case). Keys added after case ids were first published
(:data:`ID_NEUTRAL_DEFAULTS`: the ``loop`` table, ``predictor.film_mechanics`` and
``controller.tuning``) are
left out of the hash while they hold their default, so every configuration that could be
written before them keeps its id; a configuration that sets one hashes it.

Every error names the dotted key and the bad value (:class:`~fem_plant.errors.InputError`;
:class:`~fem_plant.errors.InputTypeError` for a wrong type).
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
import os
from collections.abc import Mapping
from typing import Any

from fem_plant.errors import InputError, InputTypeError
from fem_plant.rig import RigSpec, RigSpecError
from studies.loop import MAX_BITS

__all__ = [
    "CONTROLLER_KINDS",
    "DEFAULT_CONFIG",
    "ID_NEUTRAL_DEFAULTS",
    "MAX_ADC_BITS",
    "PARAMETER_ERRORS",
    "PLANT_KINDS",
    "config_id",
    "get_key",
    "loop_options",
    "normalise_config",
    "predictor_rig",
    "record_bytes",
    "set_key",
]

PLANT_KINDS = ("fem", "reduced")
CONTROLLER_KINDS = ("mpc", "pi")

#: Error name -> (rig record, field) scaled by (1 + error) in the predictor's rig.
PARAMETER_ERRORS: dict[str, tuple[str | None, str]] = {
    "bending_stiffness": ("beam", "youngs_modulus"),  # EI through E (mass unchanged)
    "beam_density": ("beam", "density"),
    "hub_inertia": ("hub", "inertia"),
    "hub_friction": ("hub", "friction"),
    "torque_constant": ("hub", "torque_constant"),
    "encoder_gain": ("hub", "encoder_gain"),
    "damping_ratio": (None, "damping_ratio"),
    "actuator_coefficient": ("actuator", "d31"),
    "sensor_coefficient": ("sensor", "d31"),
}

#: Every key a configuration has, with its default (the paper's problem on the FEM truth).
#: ``truth = {}`` is :meth:`RigSpec.paper`; ``fem_elements = None`` the plant's default mesh.
DEFAULT_CONFIG: dict[str, Any] = {
    "plant": "fem",
    "fem_elements": None,
    "process_modes": 4,
    "truth": {},
    "predictor": {
        "n_modes": 1,
        "coupling": "exact",
        "damping": "modal",
        "static_correction": False,
        "film_mechanics": False,
        "tip_mass": 0.0,
        "errors": {},
    },
    "controller": {
        "kind": "mpc",
        "Ts": 0.01,
        "p": 70,
        "m": 5,
        "output_weights": None,
        "move_weights": None,
        "tuning": None,
    },
    "manoeuvre": {
        "set_point_deg": 57.0,
        "duration": 4.0,
        "move_time": 0.0,
        "noise_std": [0.0, 0.0],
        "seed": 0,
    },
    "loop": {
        "delay": 0.0,
        "v_theta_bits": 0,
        "v_theta_range": [-10.0, 10.0],
        "v_oc_bits": 0,
        "v_oc_range": [-10.0, 10.0],
    },
}

#: Dotted key -> default, for keys added after case ids were first published: while they
#: hold this default (in normal form) :func:`config_id` leaves them out of the hash, so
#: the ids of every earlier configuration stay what they were. A whole table is left out
#: when it equals its default (``loop``).
ID_NEUTRAL_DEFAULTS: dict[str, Any] = {
    "predictor.film_mechanics": False,
    "controller.tuning": None,
    "loop": copy.deepcopy(DEFAULT_CONFIG["loop"]),
}
#: The most bits a configured ADC may have (one source: studies.loop.MAX_BITS).
MAX_ADC_BITS = MAX_BITS

# Tables whose content is checked as a whole (not against DEFAULT_CONFIG's keys).
_OPEN_TABLES = ("truth", "predictor.errors")


def _real(key: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise InputTypeError(f"{key}: must be a real number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise InputError(f"{key}: must be finite, got {value!r}")
    return value + 0.0  # -0.0 -> 0.0: one value, one identity


def _integer(key: str, value: Any, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise InputTypeError(f"{key}: must be an integer >= {minimum}, got {value!r}")
    if value < minimum:
        raise InputError(f"{key}: must be an integer >= {minimum}, got {value!r}")
    return int(value)


def _choice(key: str, value: Any, choices: tuple[str, ...]) -> str:
    if not isinstance(value, str) or value not in choices:
        raise InputError(f"{key}: must be one of {list(choices)}, got {value!r}")
    return value


def _tuning_name(value: Any) -> str | None:
    if value is None:
        return None
    from studies.controllers import TUNINGS  # the one list of tunings (imports mpc)

    return _choice("controller.tuning", value, tuple(TUNINGS))


def _table(key: str, value: Any) -> Mapping[str, Any]:
    if not isinstance(value, Mapping):
        raise InputTypeError(f"{key}: must be a table, got {value!r}")
    return value


def _check_keys(config: Mapping[str, Any], schema: Mapping[str, Any], prefix: str) -> None:
    for key, value in config.items():
        dotted = f"{prefix}{key}"
        if key not in schema:
            raise InputError(f"{dotted}: unknown key; expected one of {sorted(schema)}")
        if isinstance(schema[key], dict) and dotted not in _OPEN_TABLES:
            _check_keys(_table(dotted, value), schema[key], f"{dotted}.")


def _flag(key: str, value: Any) -> bool:
    if not isinstance(value, bool):
        raise InputTypeError(f"{key}: must be true or false, got {value!r}")
    return value


def _weights(key: str, value: Any) -> list[float] | None:
    """None, a number (every entry) or 2 numbers >= 0 -> None or 2 floats."""
    if value is None:
        return None
    scalar = isinstance(value, int | float) and not isinstance(value, bool)
    items = [value, value] if scalar else value
    if not isinstance(items, list | tuple) or len(items) != 2:
        raise InputError(f"{key}: must be a number or 2 numbers >= 0, got {value!r}")
    try:
        out = [_real(key, v) for v in items]
    except InputError:
        raise InputError(f"{key}: must be a number or 2 numbers >= 0, got {value!r}") from None
    if min(out) < 0:
        raise InputError(f"{key}: must be >= 0, got {value!r}")
    return out


def _truth_rig(changes: Any) -> RigSpec:
    changes = _table("truth", changes)
    try:
        return RigSpec.paper().replace(**changes)
    except RigSpecError as err:
        raise InputError(f"truth.{err}") from None
    except TypeError as err:  # a field given a value of a type RigSpec cannot hold
        raise InputTypeError(f"truth: {err}; got {dict(changes)!r}") from None


def predictor_rig(truth: RigSpec, predictor: Mapping[str, Any]) -> RigSpec:
    """The rig the designer believes: ``truth`` with ``predictor.tip_mass``,
    ``predictor.film_mechanics`` (whatever the truth's) and the relative
    ``predictor.errors`` applied (``value = truth_value * (1 + error)``)."""
    changes: dict[str, Any] = {
        "tip_mass": predictor["tip_mass"],
        "film_mechanics": predictor.get("film_mechanics", False),
    }
    for name, error in predictor["errors"].items():
        record, field = PARAMETER_ERRORS[name]
        if record is None:
            changes[field] = getattr(truth, field) * (1.0 + error)
        else:
            value = getattr(getattr(truth, record), field) * (1.0 + error)
            changes.setdefault(record, {})[field] = value
    try:
        return truth.replace(**changes)
    except RigSpecError as err:
        names = [
            n for n, (rec, fld) in PARAMETER_ERRORS.items() if err.path in (fld, f"{rec}.{fld}")
        ]
        key = f"predictor.errors.{names[0]}" if names else "predictor.tip_mass"
        value = predictor["errors"].get(names[0]) if names else predictor["tip_mass"]
        raise InputError(f"{key}: {value!r} gives the predictor an invalid rig: {err}") from None


def record_bytes(n_samples: int, *, mpc_horizon: int | None, shapes: int = 0) -> int:
    """Upper estimate of the memory a run's record takes, bytes.

    Per sample: the plant record, measurement, command and reference (about 200 B); for an
    MPC also its predicted outputs and planned inputs over the horizon (32 B per horizon
    step) and its estimate and timings; ``shapes`` beam shapes of up to 100 points. Doubled:
    the record is copied once when saved.
    """
    per_sample = 200 + (32 * mpc_horizon + 200 if mpc_horizon else 0)
    return 2 * (n_samples * per_sample + shapes * 1600)


def physical_memory_bytes() -> int | None:
    """This machine's physical memory, bytes (None where the OS does not say)."""
    try:
        return int(os.sysconf("SC_PHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
    except (AttributeError, OSError, ValueError):
        return None


def check_record_memory(key: str, duration: float, Ts: float, mpc_horizon: int | None) -> None:
    """InputError naming ``key`` when a run of ``duration`` s at ``Ts`` cannot fit in memory.

    The limit is this machine's physical memory: a larger record cannot be allocated, so
    the run would die on its first line (and a study would record every case failed).
    """
    limit = physical_memory_bytes()
    need = record_bytes(round(duration / Ts), mpc_horizon=mpc_horizon)
    if limit is not None and need > limit:
        raise InputError(
            f"{key}: a run of {duration:g} s at Ts = {Ts:g} s needs about {_bytes(need)} of "
            f"memory for its record, more than this machine's {_bytes(limit)}"
        )


def _bytes(n: float) -> str:
    for unit in ("B", "kB", "MB", "GB", "TB", "PB"):
        if n < 1000 or unit == "PB":
            return f"{n:.3g} {unit}"
        n /= 1000
    return f"{n:.3g} PB"  # pragma: no cover


def whole_samples(key: str, duration: float, Ts: float, ts_key: str = "controller.Ts") -> None:
    """InputError unless ``duration`` is a whole number of samples of ``Ts`` (as the
    closed loop needs, :func:`studies.harness.simulate`)."""
    n = round(duration / Ts)
    if n < 1 or abs(n * Ts - duration) > 1e-9 * duration:
        raise InputError(
            f"{key}: must be a whole number of samples of {ts_key} = {Ts:g} s, got {duration!r} s"
        )


def _default_fem_elements() -> int:
    from fem_plant.plant import DEFAULT_N_ELEMENTS  # the plant's own default (one source)

    return DEFAULT_N_ELEMENTS


def normalise_config(config: Mapping[str, Any] | None = None, *, check_memory: bool = True) -> dict:
    """Check every key of a configuration and return its normal form (see the module text).

    Parameters
    ----------
    config : mapping, optional
        A complete or partial configuration (omitted keys take :data:`DEFAULT_CONFIG`).
    check_memory : bool
        Also reject a run whose record cannot fit in this machine's memory.

    Raises
    ------
    InputError
        Naming the dotted key and the value (an unknown key, a value out of range, a
        duration that is not a whole number of samples, an invalid truth or predictor rig,
        a mesh too coarse for the films, ``controller.m > controller.p``).
    InputTypeError
        For a value of the wrong type (a number where a table belongs, ...).
    """
    from fem_plant.mesh import minimum_elements
    from reduced_model import COUPLINGS, DAMPINGS  # the model's own choices

    config = _table("config", {} if config is None else config)
    _check_keys(config, DEFAULT_CONFIG, "")

    def part(name: str) -> Mapping[str, Any]:
        given = _table(name, config.get(name, {}))
        return {**DEFAULT_CONFIG[name], **given}

    out: dict[str, Any] = {}
    out["plant"] = _choice("plant", config.get("plant", DEFAULT_CONFIG["plant"]), PLANT_KINDS)
    truth = _truth_rig(config.get("truth", {}))
    elements = config.get("fem_elements")
    elements = _default_fem_elements() if elements is None else elements
    out["fem_elements"] = _integer("fem_elements", elements, 1)
    if out["plant"] == "fem" and out["fem_elements"] < minimum_elements(truth):
        raise InputError(
            f"fem_elements: must be at least {minimum_elements(truth)} for this rig (a node at "
            f"every film end), got {out['fem_elements']}"
        )
    out["process_modes"] = _integer(
        "process_modes", config.get("process_modes", DEFAULT_CONFIG["process_modes"]), 1
    )
    out["truth"] = truth.to_dict()

    pred = part("predictor")
    errors = _table("predictor.errors", pred["errors"])
    for name in errors:
        if name not in PARAMETER_ERRORS:
            raise InputError(
                f"predictor.errors.{name}: unknown parameter error; expected one of "
                f"{sorted(PARAMETER_ERRORS)}"
            )
    normal_errors = {}
    for name in PARAMETER_ERRORS:
        key = f"predictor.errors.{name}"
        value = _real(key, errors.get(name, 0.0))
        if value <= -1.0:
            raise InputError(f"{key}: must be a relative error > -1, got {errors[name]!r}")
        normal_errors[name] = value
    tip_mass = _real("predictor.tip_mass", pred["tip_mass"])
    if tip_mass < 0:
        raise InputError(f"predictor.tip_mass: must be >= 0 kg, got {pred['tip_mass']!r}")
    out["predictor"] = {
        "n_modes": _integer("predictor.n_modes", pred["n_modes"], 1),
        "coupling": _choice("predictor.coupling", pred["coupling"], COUPLINGS),
        "damping": _choice("predictor.damping", pred["damping"], DAMPINGS),
        "static_correction": _flag("predictor.static_correction", pred["static_correction"]),
        "film_mechanics": _flag("predictor.film_mechanics", pred["film_mechanics"]),
        "tip_mass": tip_mass,
        "errors": normal_errors,
    }
    predictor_rig(truth, out["predictor"])  # raises naming the error that broke it

    ctrl = part("controller")
    Ts = _real("controller.Ts", ctrl["Ts"])
    if Ts <= 0:
        raise InputError(f"controller.Ts: must be a positive time in s, got {ctrl['Ts']!r}")
    p = _integer("controller.p", ctrl["p"], 1)
    m = _integer("controller.m", ctrl["m"], 1)
    if m > p:
        raise InputError(f"controller.m: must not exceed controller.p = {p}, got {m}")
    out["controller"] = {
        "kind": _choice("controller.kind", ctrl["kind"], CONTROLLER_KINDS),
        "Ts": Ts,
        "p": p,
        "m": m,
        "output_weights": _weights("controller.output_weights", ctrl["output_weights"]),
        "move_weights": _weights("controller.move_weights", ctrl["move_weights"]),
        "tuning": _tuning_name(ctrl["tuning"]),
    }
    if out["controller"]["output_weights"] == [0.0, 0.0]:
        raise InputError("controller.output_weights: at least one must be > 0, got [0, 0]")

    man = part("manoeuvre")
    set_point = _real("manoeuvre.set_point_deg", man["set_point_deg"])
    if set_point == 0:
        raise InputError("manoeuvre.set_point_deg: must be non-zero, got 0")
    duration = _real("manoeuvre.duration", man["duration"])
    if duration <= 0:
        raise InputError(f"manoeuvre.duration: must be > 0 s, got {man['duration']!r}")
    whole_samples("manoeuvre.duration", duration, Ts)
    move_time = _real("manoeuvre.move_time", man["move_time"])
    if move_time < 0:
        raise InputError(f"manoeuvre.move_time: must be >= 0 s, got {man['move_time']!r}")
    noise = man["noise_std"]
    bad_noise = InputError(f"manoeuvre.noise_std: must be 2 numbers >= 0 in V, got {noise!r}")
    if not isinstance(noise, list | tuple) or len(noise) != 2:
        raise bad_noise
    try:
        noise_std = [_real("manoeuvre.noise_std", v) for v in noise]
    except InputError:
        raise bad_noise from None
    if min(noise_std) < 0:
        raise bad_noise
    out["manoeuvre"] = {
        "set_point_deg": set_point,
        "duration": duration,
        "move_time": move_time,
        "noise_std": noise_std,
        "seed": _integer("manoeuvre.seed", man["seed"], 0),
    }
    out["loop"] = _loop(part("loop"), Ts)
    if check_memory:
        horizon = p if out["controller"]["kind"] == "mpc" else None
        check_record_memory("manoeuvre.duration", duration, Ts, horizon)
    return out


def _loop(loop: Mapping[str, Any], Ts: float) -> dict[str, Any]:
    """The ``loop`` table in normal form (see the module text); ``Ts`` bounds the delay."""
    delay = _real("loop.delay", loop["delay"])
    if not 0.0 <= delay <= Ts:
        raise InputError(
            f"loop.delay: must be in [0, controller.Ts = {Ts:g}] s, got {loop['delay']!r}"
        )
    out: dict[str, Any] = {"delay": delay}
    for channel in ("v_theta", "v_oc"):
        key = f"loop.{channel}_bits"
        bits = loop[f"{channel}_bits"]
        if isinstance(bits, bool) or not isinstance(bits, int) or not 0 <= bits <= MAX_ADC_BITS:
            raise InputError(
                f"{key}: must be an integer in [0, {MAX_ADC_BITS}] (0: no quantization), "
                f"got {bits!r}"
            )
        key = f"loop.{channel}_range"
        rng = loop[f"{channel}_range"]
        bad = InputError(f"{key}: must be [lower, upper] in V with lower < upper, got {rng!r}")
        if not isinstance(rng, list | tuple) or len(rng) != 2:
            raise bad
        try:
            lower, upper = (_real(key, v) for v in rng)
        except InputError:
            raise bad from None
        if not lower < upper:
            raise bad
        out[f"{channel}_bits"] = int(bits)
        out[f"{channel}_range"] = [lower, upper]
    return out


def loop_options(config: Mapping[str, Any]) -> Any:
    """The :class:`studies.loop.LoopOptions` of a normal-form configuration: its ``loop``
    table and ``manoeuvre.noise_std`` (None when both are 0)."""
    from studies.loop import LoopOptions, Quantizer

    loop, noise = config["loop"], config["manoeuvre"]["noise_std"]
    quantizers = {
        channel: Quantizer.from_bits(loop[f"{channel}_bits"], *loop[f"{channel}_range"])
        for channel in ("v_theta", "v_oc")
        if loop[f"{channel}_bits"]
    }
    return LoopOptions(
        delay=loop["delay"], noise_std=tuple(noise) if any(noise) else None, quantizers=quantizers
    )


def _id_view(config: Mapping[str, Any]) -> Any:
    """The configuration without the keys of :data:`ID_NEUTRAL_DEFAULTS` at their default."""
    view = copy.deepcopy(dict(config))
    for dotted, default in ID_NEUTRAL_DEFAULTS.items():
        *parents, leaf = dotted.split(".")
        node: Any = view
        for part in parents:
            node = node.get(part) if isinstance(node, dict) else None
        if isinstance(node, dict) and leaf in node and node[leaf] == default:
            del node[leaf]
    return view


def config_id(config: Mapping[str, Any]) -> str:
    """12 hex digits of the SHA-1 of the canonical JSON of a (normal-form) configuration,
    the keys of :data:`ID_NEUTRAL_DEFAULTS` left out while at their default."""
    text = json.dumps(_id_view(config), sort_keys=True, separators=(",", ":"))
    return hashlib.sha1(text.encode()).hexdigest()[:12]


_MISSING = object()


def get_key(config: Mapping[str, Any], dotted: str, default: Any = _MISSING) -> Any:
    """The value at a dotted key (``"predictor.errors.hub_inertia"``); KeyError if absent
    and no default is given."""
    node: Any = config
    for part in dotted.split("."):
        if not isinstance(node, Mapping) or part not in node:
            if default is _MISSING:
                raise KeyError(dotted)
            return default
        node = node[part]
    return node


def set_key(config: dict[str, Any], dotted: str, value: Any) -> dict[str, Any]:
    """Set a dotted key in place (creating tables on the way); returns ``config``."""
    parts = dotted.split(".")
    node = config
    for part in parts[:-1]:
        child = node.get(part)
        if not isinstance(child, dict):
            child = node[part] = {}
        node = child
    node[parts[-1]] = copy.deepcopy(value)
    return config
