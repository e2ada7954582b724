"""The kinds a run can name: controllers and truth plants, each declared beside its code.

A run names its truth plant (``plant = "fem"``) and its controller (``controller.kind =
"mpc"``); what the name means is its registry entry, and no module outside the entry
compares names. An entry (:class:`ControllerKind`, :class:`PlantKind`) says what the kind's
settings are (a frozen :class:`~studies.settings.Settings` dataclass: the keys it takes in
a study file, with their labels and units), how it is built for a run, how reports,
recordings and legends name and draw it, and what its record holds.

The built-in kinds live in :mod:`studies.kinds`, one module each (the paper's ``mpc`` and
``pi``, ``fem`` and ``reduced``, and others); every module there is imported the first time
a registry is read, and registers itself. A new kind is one new module in that package, or
a module of your own that calls :func:`register_controller` / :func:`register_plant` and
is imported before the study is read (``imports = ["my_kind"]`` in a study file;
:mod:`studies.mismatch.spec`).
"""

from __future__ import annotations

import importlib
import pkgutil
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Generic, TypeVar

from mpc.errors import InputError
from studies.settings import Settings

if TYPE_CHECKING:  # typing only: the registry is read by modules these import
    from fem_plant.rig import RigSpec
    from reduced_model import AssumedModesModel
    from studies.harness import Controller
    from studies.loop import LoopOptions
    from studies.plant import Plant
    from studies.run import RunSpec

__all__ = [
    "CONTROLLERS",
    "PLANTS",
    "ControllerContext",
    "ControllerKind",
    "PlantKind",
    "Registry",
    "register_controller",
    "register_plant",
]

K = TypeVar("K", "ControllerKind", "PlantKind")


@dataclass(frozen=True, eq=False)
class ControllerContext:
    """What a controller kind is built from.

    Attributes
    ----------
    rig : RigSpec
        What the designer believes the rig is (the predictor's rig).
    model : AssumedModesModel
        The designer's continuous-time model on that rig (the run's predictor).
    Ts : float
        The sample time, s.
    settings : Settings
        The kind's own settings (its ``settings`` class).
    set_point : float, optional
        The run's hub set point, rad (None: not known); the MPC's derived horizon is
        designed for it (``studies.mpc_design``).
    loop : LoopOptions, optional
        The run's loop as the designer believes it (its delay, noise and converters;
        None: not given, an ideal loop).
    """

    rig: RigSpec
    model: AssumedModesModel
    Ts: float
    settings: Any
    set_point: float | None = None
    loop: LoopOptions | None = None


@dataclass(frozen=True, eq=False)
class ControllerKind:
    """A controller a run can name (``controller.kind``).

    Attributes
    ----------
    name : str
        The name a study file gives (``"mpc"``).
    label : str
        Its name in legends and group titles (``"MPC"``).
    title : str
        Its name in a report's setup line (``"PI (symmetric optimum)"``).
    noun : str
        What the report's sentences call it (``"PI controller"``).
    settings : type
        The frozen :class:`~studies.settings.Settings` dataclass of its keys in the
        ``[controller]`` table (beside ``kind`` and ``Ts``).
    build : callable
        ``build(context: ControllerContext) -> Controller`` (``studies.harness``).
    summary : callable
        ``summary(settings) -> str``: its settings in the setup line (``"p = 70, m = 5"``;
        ``""`` for none).
    uses_model : bool
        Designed on the predictor's model (the report names the model's modes and
        coupling); False for one designed on the rig's rigid-body numbers alone.
    preview : callable
        ``preview(settings) -> int``: reference samples it is given ahead of a moving
        reference (the MPC's horizon; 0: the reference at t_k only).
    predictions : bool
        Its record holds predicted outputs (the recording's prediction tab).
    colour : tuple of 3 ints
        RGB of its runs in recordings.
    record_bytes : callable
        ``record_bytes(settings) -> int``: upper estimate of the memory the scalar fields of
        its per-step record take per sample, bytes (kept for the whole run; the memory
        check of long runs, :func:`studies.run.record_bytes`).
    window_record_bytes : callable
        ``window_record_bytes(settings) -> int``: the same for its vector fields (kept for
        the record window only, :mod:`studies.memory`), bytes per sample.
    design : callable
        ``design(settings) -> str``: its design as the report lists it beside the setup line
        (the MPC's tuning and weights; ``""`` for nothing more than the summary).
    designed : callable, optional
        ``designed(settings, context) -> str``: the same, from the controller as built on
        the run's rig (``context``: a :class:`ControllerContext`), so the line gives what
        the design actually uses (the MPC's derived horizon, the weights on the rig's
        scale, the terminal weight it kept); None: ``design``.
    build_bytes : callable
        ``build_bytes(settings, n_modes) -> int``: upper estimate of the memory building it
        takes on a predictor of ``n_modes`` flexible modes, bytes (the MPC's condensed QP;
        checked before any run, :func:`studies.run.check_memory`).
    """

    name: str
    label: str
    title: str
    noun: str
    settings: type[Settings]
    build: Callable[[ControllerContext], Controller]
    summary: Callable[[Any], str] = lambda settings: ""
    uses_model: bool = True
    preview: Callable[[Any], int | None] = lambda settings: 0
    predictions: bool = False
    colour: tuple[int, int, int] = (148, 103, 189)
    record_bytes: Callable[[Any], int] = lambda settings: 200
    window_record_bytes: Callable[[Any], int] = lambda settings: 200
    build_bytes: Callable[[Any, int], int] = lambda settings, n_modes: 0
    design: Callable[[Any], str] = lambda settings: ""
    designed: Callable[[Any, ControllerContext], str] | None = None


@dataclass(frozen=True, eq=False)
class PlantKind:
    """A truth plant a run can name (``plant``).

    Attributes
    ----------
    name : str
        The name a study file gives (``"fem"``).
    label : str
        Its name in legends and view titles (``"FEM truth"``).
    short : str
        Its short name where plants are compared (``"FEM"``).
    settings : type
        The frozen :class:`~studies.settings.Settings` dataclass of its keys (top-level
        keys of a study file, e.g. ``fem_elements``).
    build : callable
        ``build(run: RunSpec) -> Plant``: a fresh plant of the run's truth rig.
    describe : callable
        ``describe(settings) -> str``: the report's setup line (``"the Exudyn FEM truth
        (16 elements)"``).
    noun : callable
        ``noun(settings) -> str``: what the report's sentences call it (``"FEM truth"``).
    check : callable
        ``check(run: RunSpec) -> None``: raises InputError naming the key when the run's
        other parts do not suit this plant (a mesh too coarse for the films).
    outputs : tuple of str
        The plant's output names (what ``manoeuvre.noise_std`` gives one value each).
    shapes : bool
        A study's saved cases record its beam shape (the FEM).
    approximate : bool
        A model standing in for the truth (the paper's reduced process): recordings draw
        its runs lighter and over a truth's where they share a view.
    colour : tuple of 3 ints
        RGB of its open-loop runs in recordings.
    """

    name: str
    label: str
    short: str
    settings: type[Settings]
    build: Callable[[RunSpec], Plant]
    describe: Callable[[Any], str]
    noun: Callable[[Any], str]
    check: Callable[[RunSpec], None] = lambda run: None
    outputs: tuple[str, ...] = ("v_theta", "v_oc")
    shapes: bool = False
    approximate: bool = False
    colour: tuple[int, int, int] = (148, 103, 189)


class Registry(Generic[K]):
    """Named entries of one sort, in the order they were registered.

    The built-in kinds (every module of :mod:`studies.kinds`) are loaded the first time the
    registry is read.
    """

    def __init__(self, what: str, key: str) -> None:
        self.what = what
        self.key = key
        self._entries: dict[str, K] = {}

    def add(self, entry: K) -> K:
        """Register ``entry``; a second entry of the same name is refused."""
        old = self._entries.get(entry.name)
        if old is not None and old is not entry:
            raise InputError(f"{self.key}: a {self.what} {entry.name!r} is registered already")
        self._entries[entry.name] = entry
        return entry

    def remove(self, name: str) -> None:
        """Drop an entry (tests that register a kind of their own)."""
        self._entries.pop(name, None)

    def __getitem__(self, name: str) -> K:
        _load_builtin_kinds()
        try:
            return self._entries[name]
        except (KeyError, TypeError):
            raise InputError(
                f"{self.key}: must be one of {self.names()}, got {name!r}"
            ) from None

    def get(self, name: Any) -> K | None:
        _load_builtin_kinds()
        return self._entries.get(name) if isinstance(name, str) else None

    def __contains__(self, name: object) -> bool:
        _load_builtin_kinds()
        return name in self._entries

    def __iter__(self) -> Iterator[K]:
        _load_builtin_kinds()
        return iter(list(self._entries.values()))

    def names(self) -> list[str]:
        """The registered names, in order."""
        _load_builtin_kinds()
        return list(self._entries)

    def setting_keys(self) -> set[str]:
        """Every key any entry's settings take (a table shared by the kinds may hold them)."""
        return {key for entry in self for key in entry.settings.keys()}


#: Every controller kind (``controller.kind``).
CONTROLLERS: Registry[ControllerKind] = Registry("controller kind", "controller.kind")
#: Every truth plant (``plant``).
PLANTS: Registry[PlantKind] = Registry("truth plant", "plant")


def register_controller(entry: ControllerKind) -> ControllerKind:
    """Add a controller kind (its module calls this when imported)."""
    if not isinstance(entry, ControllerKind):
        raise InputError(f"register_controller: expected a ControllerKind, got {entry!r}")
    return CONTROLLERS.add(entry)


def register_plant(entry: PlantKind) -> PlantKind:
    """Add a truth plant kind (its module calls this when imported)."""
    if not isinstance(entry, PlantKind):
        raise InputError(f"register_plant: expected a PlantKind, got {entry!r}")
    return PLANTS.add(entry)


_loaded = False


def _load_builtin_kinds() -> None:
    """Import every module of :mod:`studies.kinds` (each registers its kind), once."""
    global _loaded
    if _loaded:
        return
    _loaded = True
    import studies.kinds as package

    for module in pkgutil.iter_modules(package.__path__):
        importlib.import_module(f"{package.__name__}.{module.name}")
