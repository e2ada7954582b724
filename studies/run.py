"""The typed description of one closed-loop run: what the paper job and every study case is.

A :class:`RunSpec` is frozen and checked once, when built; every error names the dotted
key of a study file and the bad value (``"controller.m: must not exceed controller.p =
70, got 80"``). Its parts:

* ``plant`` (:class:`PlantSpec`): the truth plant's kind (``"fem"``, the Exudyn truth;
  ``"reduced"``, the paper's linear N-mode process; the registry :data:`studies.registry.
  PLANTS`) and that kind's settings (``fem_elements``, ``process_modes``);
* ``truth`` (:class:`~fem_plant.rig.RigSpec`): the truth's rig, with the rig's
  imperfections (amplifier dynamics, friction, gravity, film mechanics, the sensor's input
  resistance: docs/modeling.md I3-I7);
* ``predictor`` (:class:`~studies.predictor.PredictorSpec`): the controller's model and
  what the designer gets wrong;
* ``controller`` (:class:`ControllerSpec`): its kind (the paper's ``"mpc"`` and ``"pi"``, or
  any other of :data:`studies.registry.CONTROLLERS`), the sample time and the kind's
  settings;
* ``manoeuvre`` (:class:`ManoeuvreSpec`): set point, duration, reference shape, the
  measurement noise and its seed;
* ``loop`` (:class:`LoopSpec`): the sampled loop's imperfections (I1, I2).

The plain-dict form (:meth:`RunSpec.to_dict`, :meth:`RunSpec.from_dict`) is a study file's
and a result record's: top-level ``plant`` with the plant kind's keys beside it
(``fem_elements``), then one table per part, every key present, real values as floats,
sequences as lists. It round-trips exactly, and it is the *normal form*: two runs are the
same exactly when their dicts are equal. A case's identity is the hash of that form as it
was first published (:mod:`studies.run_id`).

Study axes change runs by dotted keys (:meth:`RunSpec.with_changes`,
``"predictor.errors.hub_inertia"``), reports label them (:func:`key_label`), and
:func:`is_key` tells which dotted keys exist. The builder that turns a run into a plant, a
controller and a reference is :mod:`studies.build`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import MISSING, dataclass, field, fields
from functools import cached_property, lru_cache
from typing import TYPE_CHECKING, Any, TypeVar

from fem_plant.rig import (
    AmplifierLimits,
    BeamSpec,
    HubSpec,
    MotorSpec,
    PiezoFilmSpec,
    RigSpec,
    RigSpecError,
)
from mpc.errors import InputError, InputTypeError, under
from mpc.validation import check_integer, check_memory_need, check_real, is_real, type_error
from studies.memory import DEFAULT_RECORD_WINDOW, check_record_fits, window_samples
from studies.memory import record_bytes as record_bytes_of
from studies.predictor import PARAMETER_ERRORS, PredictorSpec
from studies.registry import CONTROLLERS, PLANTS, ControllerKind, PlantKind
from studies.settings import Settings, param, plain

if TYPE_CHECKING:
    from studies.loop import LoopOptions
    from studies.registry import Registry

S = TypeVar("S", bound=Settings)

__all__ = [
    "MAX_SET_POINT_DEG",
    "ControllerSpec",
    "LoopSpec",
    "ManoeuvreSpec",
    "PlantSpec",
    "RunSpec",
    "check_memory",
    "get_key",
    "is_key",
    "key_label",
    "record_bytes",
    "set_key",
    "truth_rig",
]

#: The most bits a configured ADC may have (one source: studies.loop.MAX_BITS).
MAX_ADC_BITS = 32
#: The parts of a run, in the order of its dict form.
PARTS = ("truth", "predictor", "controller", "manoeuvre", "loop")
_RIG_RECORDS: dict[str, type] = {
    "beam": BeamSpec,
    "hub": HubSpec,
    "sensor": PiezoFilmSpec,
    "actuator": PiezoFilmSpec,
    "amplifier": AmplifierLimits,
    "motor": MotorSpec,  # optional: no key in a run's dict without one (id-neutral)
}



def _check_other_kinds(
    registry: Registry[ControllerKind] | Registry[PlantKind],
    entry: ControllerKind | PlantKind,
    data: Mapping[str, Any],
    path: str,
) -> None:
    """Check the keys a table gives for kinds other than ``entry``'s (a grid over the kind
    shares one table): they are not used by this run, but a bad value is still an error,
    named by its key."""
    for other in registry:
        if other is entry:
            continue
        given = {k: data[k] for k in other.settings.keys() if k in data}
        given = {k: v for k, v in given.items() if k not in entry.settings.keys()}
        if given:
            other.settings.from_dict(given, path)


def _kind_settings(entry: ControllerKind | PlantKind, given: Any, key: str, noun: str) -> Settings:
    """A kind's settings: ``given``, checked to be of the entry's class, or its defaults."""
    settings = entry.settings() if given is None else given
    if not isinstance(settings, entry.settings):
        raise InputTypeError(
            f"{key}: settings of a {entry.name!r} {noun} must be a {entry.settings.__name__}, "
            f"got {type(settings).__name__}"
        )
    return settings


# ----------------------------------------------------------------------------- the parts
@dataclass(frozen=True)
class PlantSpec:
    """The truth plant: a kind of :data:`studies.registry.PLANTS` and its settings.

    Attributes
    ----------
    kind : str
        ``"fem"`` (the Exudyn truth) or ``"reduced"`` (the paper's linear process), or any
        registered plant kind.
    settings : Settings
        The kind's settings (its entry's ``settings`` class; None: its defaults).
    """

    kind: str = "fem"
    settings: Any = None

    def __post_init__(self) -> None:
        settings = _kind_settings(PLANTS[self.kind], self.settings, "plant", "plant")
        object.__setattr__(self, "settings", settings)

    @property
    def entry(self) -> PlantKind:
        """The kind's registry entry."""
        return PLANTS[self.kind]

    def to_dict(self) -> dict[str, Any]:
        """``{"plant": kind, **settings}``: the top-level keys of a run's dict."""
        return {"plant": self.kind, **self.settings.to_dict()}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> PlantSpec:
        """From a run's top-level keys: ``plant`` and the kind's keys (other kinds' keys are
        accepted and not used: a grid over ``plant`` shares one file)."""
        kind = data.get("plant", "fem")
        entry = PLANTS[kind]
        _check_other_kinds(PLANTS, entry, data, "")
        own = entry.settings.keys()
        settings = entry.settings.from_dict({k: v for k, v in data.items() if k in own})
        return cls(kind, settings)


@dataclass(frozen=True)
class ControllerSpec:
    """The controller: a kind of :data:`studies.registry.CONTROLLERS`, its sample time and
    the kind's settings.

    Attributes
    ----------
    kind : str
        ``"mpc"``, ``"pi"`` or any other registered controller kind.
    Ts : float
        Sample time, s (G5: 0.01).
    settings : Settings
        The kind's settings (its entry's ``settings`` class; None: its defaults).
    """

    kind: str = "mpc"
    Ts: float = 0.01
    settings: Any = None

    def __post_init__(self) -> None:
        entry = CONTROLLERS[self.kind]
        Ts = check_real("Ts", self.Ts, type_error=type_error)
        if Ts <= 0:
            raise InputError(f"Ts: must be a positive time in s, got {self.Ts!r}")
        object.__setattr__(self, "Ts", Ts)
        settings = _kind_settings(entry, self.settings, "settings", "controller")
        object.__setattr__(self, "settings", settings)

    @property
    def entry(self) -> ControllerKind:
        """The kind's registry entry."""
        return CONTROLLERS[self.kind]

    def to_dict(self) -> dict[str, Any]:
        """``{"kind", "Ts", **settings}``: the ``[controller]`` table."""
        return {"kind": self.kind, "Ts": self.Ts, **self.settings.to_dict()}

    @classmethod
    def from_dict(cls, data: Any, path: str = "controller") -> ControllerSpec:
        """From a ``[controller]`` table; keys of the other kinds' settings are accepted and
        not used (a grid over ``controller.kind`` shares one table)."""
        if not isinstance(data, Mapping):
            raise InputTypeError(f"{path}: must be a table, got {data!r}")
        kind = data.get("kind", "mpc")
        try:
            entry = CONTROLLERS[kind]
        except InputError as err:
            raise InputError(f"{path}.kind: {str(err).split(': ', 1)[1]}") from None
        own = entry.settings.keys()
        others = CONTROLLERS.setting_keys() - set(own)
        _check_other_kinds(CONTROLLERS, entry, data, path)
        unknown = set(data) - {"kind", "Ts", *own, *others}
        if unknown:
            key = sorted(unknown)[0]
            raise InputError(
                f"{path}.{key}: unknown key; expected one of "
                f"{sorted({'kind', 'Ts', *own, *others})}"
            )
        settings = entry.settings.from_dict(
            {k: v for k, v in data.items() if k in own}, path, ignore=frozenset(others)
        )
        try:
            return cls(kind, data.get("Ts", 0.01), settings)
        except InputError as err:
            raise under(path, err) from None


#: The largest set point, deg: ten turns. A positioning move of a single link; far beyond
#: it the angle sensor's voltage leaves any converter's range (the paper's rig: 0.398 V/rad,
#: 25 V at ten turns) and the manoeuvre is no longer a vibration-control problem (issue 22
#: item 8: 1e300 deg was accepted, and its case "ok" with the QP failing at every sample).
MAX_SET_POINT_DEG = 3600.0


@dataclass(frozen=True)
class ManoeuvreSpec(Settings):
    """The manoeuvre: where the hub goes, for how long, and how it is measured.

    Attributes
    ----------
    set_point_deg : float
        Target hub angle, degrees (the paper: 57, G8); non-zero, at most
        :data:`MAX_SET_POINT_DEG` (ten turns) either way.
    duration : float
        Run length, s (a whole number of samples of ``controller.Ts``).
    move_time : float
        0: a set-point step; > 0: a quintic reference from rest at 0 to rest at the set
        point over this time, s, previewed by a controller that looks ahead (the MPC).
    noise_std : tuple of float
        Standard deviation of white measurement noise on each plant output ([v_theta,
        v_oc] on the paper's rig, then one per sensor of the rig's arrays, in its units),
        V. All zeros (the default) is no noise on any rig.
    seed : int
        Seed of the measurement noise.
    """

    set_point_deg: float = field(default=57.0, metadata=param("set point", "deg"))
    duration: float = field(default=4.0, metadata=param("duration", "s"))
    move_time: float = field(default=0.0, metadata=param("move time", "s"))
    noise_std: tuple[float, ...] = field(
        default=(0.0, 0.0), metadata=param("sensor noise std [v_theta, v_oc]", "V")
    )
    seed: int = field(default=0, metadata=param("noise seed"))

    def __post_init__(self) -> None:
        put = object.__setattr__
        set_point = check_real("set_point_deg", self.set_point_deg, type_error=type_error)
        if set_point == 0:
            raise InputError("set_point_deg: must be non-zero, got 0")
        if abs(set_point) > MAX_SET_POINT_DEG:
            raise InputError(
                f"set_point_deg: must be within +-{MAX_SET_POINT_DEG:g} deg (ten turns, a "
                f"positioning move of one link), got {set_point!r}"
            )
        put(self, "set_point_deg", set_point)
        duration = check_real("duration", self.duration, type_error=type_error)
        if duration <= 0:
            raise InputError(f"duration: must be > 0 s, got {self.duration!r}")
        put(self, "duration", duration)
        move_time = check_real("move_time", self.move_time, type_error=type_error)
        if move_time < 0:
            raise InputError(f"move_time: must be >= 0 s, got {self.move_time!r}")
        put(self, "move_time", move_time)
        noise = self.noise_std
        good = (
            isinstance(noise, list | tuple)
            and len(noise) >= 1
            and all(is_real(v) and math.isfinite(v) and v >= 0 for v in noise)
        )
        if not good:
            raise InputError(
                f"noise_std: must be numbers >= 0 in V, one per plant output, got {noise!r}"
            )
        put(self, "noise_std", tuple(float(v) + 0.0 for v in noise))
        put(self, "seed", check_integer("seed", self.seed, minimum=0, type_error=type_error))

    @property
    def set_point_rad(self) -> float:
        """The set point, rad (57 degrees = 0.9948 rad)."""
        return math.radians(self.set_point_deg)


@dataclass(frozen=True)
class LoopSpec(Settings):
    """The sampled loop's imperfections (:mod:`studies.loop`, docs/modeling.md I1, I2),
    each off by default. The white noise is ``manoeuvre.noise_std``; the sensor electronics
    (I7) are the rig's (``truth.sensor.input_resistance``).

    Attributes
    ----------
    delay : float
        Computational delay tau_d, s, in [0, controller.Ts].
    v_theta_bits, v_oc_bits : int
        0: the exact value; N in 1..32: an ideal N-bit ADC on that channel.
    v_theta_range, v_oc_range : tuple of 2 floats
        That converter's input range [lower, upper], V (default +-10 V, a common data
        acquisition range; the step is ``(upper - lower) / 2^N``).
    """

    delay: float = field(default=0.0, metadata=param("computational delay (I1)", "s"))
    v_theta_bits: int = field(default=0, metadata=param("encoder ADC bits (I2)", "bits"))
    v_theta_range: tuple[float, float] = field(
        default=(-10.0, 10.0), metadata=param("encoder ADC range (I2)", "V")
    )
    v_oc_bits: int = field(default=0, metadata=param("sensor ADC bits (I2)", "bits"))
    v_oc_range: tuple[float, float] = field(
        default=(-10.0, 10.0), metadata=param("sensor ADC range (I2)", "V")
    )

    def __post_init__(self) -> None:
        delay = check_real("delay", self.delay, type_error=type_error)
        if delay < 0.0:
            raise InputError(f"delay: must be in [0, controller.Ts] s, got {self.delay!r}")
        object.__setattr__(self, "delay", delay)
        for channel in ("v_theta", "v_oc"):
            bits = getattr(self, f"{channel}_bits")
            if not (is_real(bits) and isinstance(bits, int) and 0 <= bits <= MAX_ADC_BITS):
                raise InputError(
                    f"{channel}_bits: must be an integer in [0, {MAX_ADC_BITS}] (0: no "
                    f"quantization), got {bits!r}"
                )
            rng = getattr(self, f"{channel}_range")
            ok = isinstance(rng, list | tuple) and len(rng) == 2
            ok = ok and all(is_real(v) and math.isfinite(v) for v in rng) and rng[0] < rng[1]
            if not ok:
                raise InputError(
                    f"{channel}_range: must be [lower, upper] in V with lower < upper, got "
                    f"{rng!r}"
                )
            object.__setattr__(self, f"{channel}_range", (float(rng[0]) + 0.0, float(rng[1]) + 0.0))

    def options(self, noise_std: tuple[float, ...]) -> LoopOptions:
        """The :class:`studies.loop.LoopOptions` of this table and the manoeuvre's noise
        (None when every value is 0): ``Quantizer.from_bits(N, lower, upper)`` per channel."""
        from studies.loop import LoopOptions, Quantizer

        quantizers = {
            channel: Quantizer.from_bits(
                getattr(self, f"{channel}_bits"), *getattr(self, f"{channel}_range")
            )
            for channel in ("v_theta", "v_oc")
            if getattr(self, f"{channel}_bits")
        }
        noise = tuple(noise_std) if any(noise_std) else None
        return LoopOptions(delay=self.delay, noise_std=noise, quantizers=quantizers)


# ----------------------------------------------------------------------------- the run
@dataclass(frozen=True)
class RunSpec:
    """One closed-loop run, every part checked, and the parts against each other.

    Attributes
    ----------
    plant : PlantSpec
        The truth plant (default the FEM truth at its default mesh).
    truth : RigSpec
        The truth's rig (default :meth:`RigSpec.paper`).
    predictor : PredictorSpec
        The controller's model and the designer's errors.
    controller : ControllerSpec
        The controller (default the paper's MPC at Ts = 0.01 s).
    manoeuvre : ManoeuvreSpec
        The manoeuvre (default the paper's 57 degree step, 4 s).
    loop : LoopSpec
        The loop's imperfections (default none).

    Raises
    ------
    InputError
        Naming the dotted key and the value: a predictor whose errors give an invalid rig,
        a mesh too coarse for the films, a duration that is not a whole number of samples,
        a delay beyond Ts, a noise level per output of another plant.
    """

    plant: PlantSpec = field(default_factory=PlantSpec)
    truth: RigSpec = field(default_factory=RigSpec.paper)
    predictor: PredictorSpec = field(default_factory=PredictorSpec)
    controller: ControllerSpec = field(default_factory=ControllerSpec)
    manoeuvre: ManoeuvreSpec = field(default_factory=ManoeuvreSpec)
    loop: LoopSpec = field(default_factory=LoopSpec)

    def __post_init__(self) -> None:
        kinds = {
            "plant": PlantSpec, "truth": RigSpec, "predictor": PredictorSpec,
            "controller": ControllerSpec, "manoeuvre": ManoeuvreSpec, "loop": LoopSpec,
        }  # fmt: skip
        for name, cls in kinds.items():
            if not isinstance(getattr(self, name), cls):
                raise InputTypeError(
                    f"{name}: must be a {cls.__name__}, got {type(getattr(self, name)).__name__}"
                )
        try:
            if self.predictor.source == "identified":
                # Identified when first needed (tests on the FEM truth and a fit: seconds);
                # the data sheet it starts from is checked now, as the design's rig.
                self.predictor.rig(self.truth, identified=self.predictor.datasheet)
                rig = None
            else:
                rig = _predictor_rig(self.predictor, self.truth)
        except InputError as err:
            raise under("predictor", err) from None
        object.__setattr__(self, "_predictor_rig", rig)
        self.plant.entry.check(self)
        Ts, man = self.controller.Ts, self.manoeuvre
        n = round(man.duration / Ts)
        if n < 1 or abs(n * Ts - man.duration) > 1e-9 * man.duration:
            raise InputError(
                f"manoeuvre.duration: must be a whole number of samples of controller.Ts = "
                f"{Ts:g} s, got {man.duration!r} s"
            )
        if self.loop.delay > Ts:
            raise InputError(
                f"loop.delay: must be in [0, controller.Ts = {Ts:g}] s, got {self.loop.delay!r}"
            )
        # The plant kind's outputs and the truth rig's sensor arrays' (issue 20); the
        # default, no noise at all, fits every rig.
        outputs = (*self.plant.entry.outputs, *(x.name for x in self.truth.sensors))
        silent = not any(man.noise_std)
        if len(man.noise_std) != len(outputs) and not (silent and self.truth.sensors):
            raise InputError(
                f"manoeuvre.noise_std: must be {len(outputs)} numbers >= 0 in V (one per "
                f"output of the {self.plant.kind!r} plant: {list(outputs)}), got "
                f"{list(man.noise_std)}"
            )

    # ------------------------------------------------------------------ derived
    @property
    def predictor_rig(self) -> RigSpec:
        """The rig the designer believes (:meth:`PredictorSpec.rig` of the truth; with
        ``predictor.source = "identified"`` the rig identified from the tests on the
        truth, computed the first time it is asked for)."""
        rig = self._predictor_rig  # type: ignore[attr-defined]
        if rig is None:
            from studies.identification import identified_rig

            found = identified_rig(
                self.truth,
                self.predictor.datasheet,  # type: ignore[arg-type]
                seed=self.predictor.identification_seed,
                Ts=self.controller.Ts,
                delay=self.loop.delay,
            )
            rig = self.predictor.rig(self.truth, identified=found)
            object.__setattr__(self, "_predictor_rig", rig)
        return rig  # type: ignore[no-any-return]

    @property
    def base_rig(self) -> RigSpec | None:
        """The rig the run was started from (a study's ``rig`` file; None: the paper's),
        the data sheet of a predictor with ``source = "datasheet"`` or ``"identified"``."""
        return self.__dict__.get("_base_rig")

    @property
    def theta_ref(self) -> float:
        """The set point, rad."""
        return self.manoeuvre.set_point_rad

    @property
    def n_samples(self) -> int:
        """Controller samples in the run."""
        return round(self.manoeuvre.duration / self.controller.Ts)

    @cached_property
    def _parts(self) -> dict[str, dict[str, Any]]:
        """Each part's dict form (the plant's: its top-level keys); computed once."""
        return {name: getattr(self, name).to_dict() for name in ("plant", *PARTS)}

    @cached_property
    def _dict(self) -> dict[str, Any]:
        parts = self._parts
        return {**parts["plant"], **{name: parts[name] for name in PARTS}}

    def to_dict(self) -> dict[str, Any]:
        """The run as plain values: its normal form (module docstring); a new dict."""
        return _copy(self._dict)

    def get(self, dotted: str) -> Any:
        """The value at a dotted key of :meth:`to_dict` (``"predictor.errors.hub_inertia"``);
        KeyError if the run has no such key."""
        return get_key(self._dict, dotted)

    def run_id(self) -> str:
        """The run's identity (:func:`studies.run_id.run_id`): 12 hex digits."""
        from studies.run_id import run_id

        return run_id(self)

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_dict(
        cls, data: Mapping[str, Any] | None = None, *, rig: RigSpec | None = None
    ) -> RunSpec:
        """A run from a (partial) plain dict: omitted keys take their defaults. Errors name
        the dotted key.

        Parameters
        ----------
        data : mapping, optional
            The run's tables; ``truth`` is a table of changes to ``rig`` (or a whole
            :class:`RigSpec`).
        rig : RigSpec, optional
            The rig the run starts from (a study's ``rig`` file; default
            :meth:`RigSpec.paper`): the truth is this rig with the ``truth`` table's
            changes, and ``predictor.tip_mass``, when the table omits it, is this rig's tip
            mass (the payload of the rig as built is known to the designer; a
            ``truth.tip_mass`` beyond it is not).
        """
        data = {} if data is None else data
        if not isinstance(data, Mapping):
            raise InputTypeError(f"config: must be a table, got {data!r}")
        allowed = {"plant", *PLANTS.setting_keys(), *PARTS}
        for key in data:
            if key not in allowed:
                raise InputError(f"{key}: unknown key; expected one of {sorted(allowed)}")
        if rig is not None:
            if not isinstance(rig, RigSpec):
                raise InputTypeError(f"rig: must be a RigSpec, got {type(rig).__name__}")
            predictor = data.get("predictor", {})
            if isinstance(predictor, Mapping) and "tip_mass" not in predictor:
                predictor = {**predictor, "tip_mass": rig.tip_mass}
            truth = data.get("truth", {})
            if not isinstance(truth, RigSpec):
                truth = truth_rig(truth, rig)
            data = {**data, "truth": truth, "predictor": predictor}
        return cls._build(data, {}, rig)

    @classmethod
    def _build(
        cls, data: Mapping[str, Any], keep: Mapping[str, Any], base: RigSpec | None = None
    ) -> RunSpec:
        """The run of ``data``'s parts, reusing the built parts in ``keep``; ``base`` is the
        rig the run starts from (the data sheet of a predictor that reads one)."""
        builders = {
            "plant": lambda: PlantSpec.from_dict(data),
            "truth": lambda: truth_rig(data.get("truth", {})),
            "predictor": lambda: _with_datasheet(_part(PredictorSpec, data, "predictor"), base),
            "controller": lambda: ControllerSpec.from_dict(data.get("controller", {})),
            "manoeuvre": lambda: _part(ManoeuvreSpec, data, "manoeuvre"),
            "loop": lambda: _part(LoopSpec, data, "loop"),
        }
        parts = {name: keep[name] if name in keep else make() for name, make in builders.items()}
        run = cls(**parts)
        object.__setattr__(run, "_base_rig", base)
        return run

    def with_changes(self, changes: Mapping[str, Any]) -> RunSpec:
        """A new run with some dotted keys set (``{"controller.kind": "pi",
        "truth.hub.coulomb_friction": 0.3}``), checked again.

        Only the parts a change touches are built again. A key of a kind's settings that
        the new kind does not have is dropped (``controller.p`` of a PI run).
        """
        if not changes:
            return self
        data = dict(self._dict)  # shallow: a part's table is copied before it is changed
        touched: set[str] = set()
        truth_changes: dict[str, Any] = {}
        for dotted, value in changes.items():
            if not isinstance(dotted, str) or not is_key(dotted):
                raise InputError(f"{dotted}: not a configuration key")
            top = dotted.split(".", 1)[0]
            part = "plant" if top not in PARTS else top
            if top == "truth" and "." in dotted:
                set_key(truth_changes, dotted.split(".", 1)[1], value)
            else:
                if part in PARTS and part not in touched:
                    data[part] = _copy(data[part])
                set_key(data, dotted, value)
            touched.add(part)
        keep: dict[str, Any] = {
            name: getattr(self, name) for name in ("plant", *PARTS) if name not in touched
        }
        if truth_changes:
            try:
                keep["truth"] = self.truth.replace(**truth_changes)
            except RigSpecError as err:
                raise InputError(f"truth.{err}") from None
            except TypeError as err:
                raise InputTypeError(f"truth: {err}; got {truth_changes!r}") from None
        new = type(self)._build(data, keep, self.base_rig)
        # The dict form of every part the changes left alone is this run's.
        same = [name for name in keep if name != "truth" or not truth_changes]
        new.__dict__["_parts"] = {
            name: self._parts[name] if name in same else getattr(new, name).to_dict()
            for name in ("plant", *PARTS)
        }
        return new

    def defaults(self) -> dict[str, Any]:
        """The dict form of a run of the same kinds with every setting at its default and
        every rig field at its dataclass default (what a key is neutral at, for the
        identity: :mod:`studies.run_id`); do not modify it (it is shared)."""
        return _defaults(self.plant.kind, self.controller.kind)


@lru_cache(maxsize=64)
def _defaults(plant_kind: str, controller_kind: str) -> dict[str, Any]:
    return {
        **PlantSpec(plant_kind).to_dict(),
        "truth": _rig_defaults(),
        "predictor": PredictorSpec().to_dict(),
        "controller": ControllerSpec(controller_kind).to_dict(),
        "manoeuvre": ManoeuvreSpec().to_dict(),
        "loop": LoopSpec().to_dict(),
    }


def _with_datasheet(predictor: PredictorSpec, base: RigSpec | None) -> PredictorSpec:
    """``predictor`` with the run's data sheet filled in where its source reads one and
    none is given (``base``; None: the paper's rig)."""
    if predictor.source == "truth" or predictor.datasheet is not None:
        return predictor
    return predictor.replace(datasheet=RigSpec.paper() if base is None else base)


@lru_cache(maxsize=256)
def _predictor_rig(predictor: PredictorSpec, truth: RigSpec) -> RigSpec:
    """:meth:`PredictorSpec.rig` of ``truth``, remembered for the parts a study's cases
    share (both are frozen and hashable)."""
    return predictor.rig(truth)


def _part(cls: type[S], data: Mapping[str, Any], name: str) -> S:
    table = data.get(name, {})
    if not isinstance(table, Mapping):
        raise InputTypeError(f"{name}: must be a table, got {table!r}")
    if name == "predictor" and "errors" in table and not isinstance(table["errors"], Mapping):
        raise InputTypeError(f"predictor.errors: must be a table, got {table['errors']!r}")
    return cls.from_dict(table, name)


def truth_rig(changes: Any, base: RigSpec | None = None) -> RigSpec:
    """The truth rig of a ``truth`` table: changes to ``base`` (default
    :meth:`RigSpec.paper`); a whole :class:`RigSpec` is taken as it is."""
    if isinstance(changes, RigSpec):
        return changes
    if not isinstance(changes, Mapping):
        raise InputTypeError(f"truth: must be a table, got {changes!r}")
    try:
        return (RigSpec.paper() if base is None else base).replace(**changes)
    except RigSpecError as err:
        raise InputError(f"truth.{err}") from None
    except TypeError as err:  # a field given a value of a type RigSpec cannot hold
        raise InputTypeError(f"truth: {err}; got {dict(changes)!r}") from None


def _rig_defaults() -> dict[str, Any]:
    """Every rig field that has a dataclass default, at that default, as plain values."""
    out: dict[str, Any] = {}
    for name, cls in _RIG_RECORDS.items():
        out[name] = {f.name: plain(f.default) for f in fields(cls) if f.default is not MISSING}
    for f in fields(RigSpec):
        if f.name not in _RIG_RECORDS and f.default is not MISSING:
            out[f.name] = plain(f.default)
    return out


def _copy(node: Any) -> Any:
    if isinstance(node, dict):
        return {k: _copy(v) for k, v in node.items()}
    if isinstance(node, list):
        return [_copy(v) for v in node]
    return node


# ----------------------------------------------------------------------------- dotted keys
_MISSING = object()


def get_key(config: Mapping[str, Any], dotted: str, default: Any = _MISSING) -> Any:
    """The value at a dotted key of a plain dict; KeyError if absent and no default."""
    node: Any = config
    for part in dotted.split("."):
        if not isinstance(node, Mapping) or part not in node:
            if default is _MISSING:
                raise KeyError(dotted)
            return default
        node = node[part]
    return node


def set_key(config: dict[str, Any], dotted: str, value: Any) -> dict[str, Any]:
    """Set a dotted key of a plain dict in place (creating tables on the way); returns it."""
    parts = dotted.split(".")
    node = config
    for part in parts[:-1]:
        child = node.get(part)
        if not isinstance(child, dict):
            child = node[part] = {}
        node = child
    node[parts[-1]] = _copy(plain(value))
    return config


def _settings_label(classes: list[type[Settings]], key: str) -> tuple[str, str] | None:
    for cls in classes:
        found = cls.label(key)
        if found is not None:
            return found
    return None


def key_label(dotted: str) -> tuple[str, str] | None:
    """(readable label, unit) of a dotted key, from the field that defines it: the parts'
    and kinds' field metadata, the rig's fields, the predictor's parameter errors (in %).
    None for a key without a label."""
    top, _, rest = dotted.partition(".")
    if top == "plant" and not rest:
        return ("truth plant", "")
    if top == "truth":
        return _rig_label(rest)
    if top == "predictor":
        return PredictorSpec.label(rest)
    if top == "controller":
        if rest == "kind":
            return ("controller", "")
        if rest == "Ts":
            return ("sample time Ts", "s")
        return _settings_label([e.settings for e in CONTROLLERS], rest)
    if top == "manoeuvre":
        return ManoeuvreSpec.label(rest)
    if top == "loop":
        return LoopSpec.label(rest)
    if not rest:
        return _settings_label([e.settings for e in PLANTS], top)
    return None


def _rig_label(path: str) -> tuple[str, str] | None:
    """A rig field's label and unit from its metadata; a film's under the film's name."""
    record, _, name = path.partition(".")
    cls = _RIG_RECORDS.get(record) if name else RigSpec
    for f in fields(cls) if cls is not None else ():
        if f.name == (name or record) and "label" in f.metadata:
            label = f.metadata["label"]
            if cls is PiezoFilmSpec:
                label = f"{record} {label}"
            return label, f.metadata.get("unit", "")
    return None


def is_key(dotted: str) -> bool:
    """Whether ``dotted`` names a value (a leaf) of a run's dict form, for any kind."""
    top, _, rest = dotted.partition(".")
    if top == "plant" or (not rest and top in PLANTS.setting_keys()):
        return not rest
    if top == "truth":
        record, _, name = rest.partition(".")
        if record in _RIG_RECORDS:
            return name in {f.name for f in fields(_RIG_RECORDS[record])}
        return not name and record in {f.name for f in fields(RigSpec)} - set(_RIG_RECORDS)
    if top == "predictor":
        if rest.startswith("errors."):
            return rest.split(".", 1)[1] in PARAMETER_ERRORS
        return rest in PredictorSpec.keys() and rest != "errors"
    if top == "controller":
        return rest in {"kind", "Ts", *CONTROLLERS.setting_keys()}
    if top == "manoeuvre":
        return rest in ManoeuvreSpec.keys()
    if top == "loop":
        return rest in LoopSpec.keys()
    return False


# ----------------------------------------------------------------------------- memory
#: Bytes of the loop's record per sample of a run on one of the rig's plants, an upper
#: estimate: the plant's signals and time (up to 10 floats), the sample time, measurement,
#: command and reference (7 floats), with room for a plant of a few more signals.
LOOP_BYTES_PER_SAMPLE = 200


def record_bytes(run: RunSpec, *, shapes: int = 0) -> int:
    """Upper estimate of the memory a run's record takes, bytes (:mod:`studies.memory`).

    Per sample: the loop's record (:data:`LOOP_BYTES_PER_SAMPLE`) and the controller's
    scalar record fields (its kind's ``record_bytes``); for the samples of the default
    record window (:data:`studies.memory.DEFAULT_RECORD_WINDOW`, what ``simulate`` keeps of
    the wide data), its vector fields (its kind's ``window_record_bytes``: for an MPC its
    predicted outputs and planned inputs over the horizon, 32 B per horizon step, and its
    estimate) and ``shapes`` beam shapes of up to 100 points. Doubled: the record is copied
    once when saved.
    """
    controller = run.controller
    entry, settings = controller.entry, controller.settings
    n = run.n_samples
    per_window = entry.window_record_bytes(settings)
    n_window = window_samples(DEFAULT_RECORD_WINDOW, controller.Ts, n)
    need = record_bytes_of(
        n, LOOP_BYTES_PER_SAMPLE + entry.record_bytes(settings), n_window, per_window
    )
    return need + 2 * shapes * 1600


def check_memory(run: RunSpec, key: str = "manoeuvre.duration") -> None:
    """InputError when the run cannot fit in this machine's memory: building its
    controller (naming ``controller``: an MPC's horizons size its QP), or its record
    (naming ``key``). A larger allocation cannot be made, so the run would die on its
    first line with numpy's MemoryError (and a study would record every case failed)."""
    controller = run.controller
    entry = controller.entry
    summary = entry.summary(controller.settings)
    check_memory_need(
        "controller",
        entry.build_bytes(controller.settings, run.predictor.n_modes),
        f"building the {entry.label}{f' ({summary})' if summary else ''}",
    )
    check_record_fits(key, run.manoeuvre.duration, controller.Ts, record_bytes(run))
