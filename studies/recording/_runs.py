"""Which view a run goes to, its colour and its name in a legend (from the run's key).

The plant and controller parts of a key (``fem/mpc``) are looked up in the registries
(:mod:`studies.registry`: each kind's label, short name and colour); other parts (the
summary's ``best``, ``nominal``, ``worst``) have their own colours here.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

from fem_plant.errors import InputError

#: Run colour of the summary recording's roles (the key's last part).
_ROLE_COLOURS: dict[str, tuple[int, int, int]] = {
    "best": (44, 160, 44),
    "nominal": (31, 119, 180),
    "worst": (214, 39, 40),
}


def _plant(name: str) -> Any:
    from studies.registry import PLANTS

    return PLANTS.get(name)


def _controller(name: str) -> Any:
    from studies.registry import CONTROLLERS

    return CONTROLLERS.get(name)


def _controller_label(name: str) -> str:
    entry = _controller(name)
    return entry.label if entry is not None else name


def _plant_short(name: str) -> str:
    entry = _plant(name)
    return entry.short if entry is not None else name


def _approximate(name: str) -> bool:
    """A plant that stands in for the truth (its kind's ``approximate``: the reduced
    process): drawn lighter, thinner and over the truth where they share a view."""
    entry = _plant(name)
    return bool(entry is not None and entry.approximate)


def _truth(name: str) -> bool:
    """A registered plant that is a truth (the FEM): drawn wide, under the others."""
    entry = _plant(name)
    return bool(entry is not None and not entry.approximate)
_FALLBACK_COLOURS: tuple[tuple[int, int, int], ...] = (
    (148, 103, 189),
    (140, 86, 75),
    (227, 119, 194),
    (23, 190, 207),
    (188, 189, 34),
    (127, 127, 127),
)
_COLOUR_NAMES: dict[tuple[int, int, int], str] = {
    (31, 119, 180): "blue",
    (255, 127, 14): "orange",
    (44, 160, 44): "green",
    (214, 39, 40): "red",
    (148, 103, 189): "purple",
    (140, 86, 75): "brown",
    (227, 119, 194): "pink",
    (23, 190, 207): "cyan",
    (188, 189, 34): "olive",
    (127, 127, 127): "grey",
}
_RUN_PART = re.compile(r"[A-Za-z0-9_\-]+")
#: Key parts reserved for entities that are not runs.
RESERVED = frozenset({"set_point", "hub"})
#: The group of every closed-loop run.
MANOEUVRE = "manoeuvre"
_OPEN_LOOP = "open_loop"


def check_run_name(name: object) -> str:
    """Return ``name`` if it is a valid run key, else raise InputError naming it."""
    if not isinstance(name, str) or not all(_RUN_PART.fullmatch(p) for p in name.split("/")):
        raise InputError(
            f"run name {name!r} must be '/'-separated parts of letters, digits, '_' and '-'"
            " (e.g. 'fem/mpc')"
        )
    if name in RESERVED or name.split("/")[0] in RESERVED:
        raise InputError(f"run name {name!r} is reserved (set_point, hub)")
    return name


@dataclass(frozen=True)
class RunInfo:
    """Where and how one run is drawn, from its key ``[<plant>/...]<controller>``.

    Attributes
    ----------
    name : str
        The run's key, e.g. ``"fem/mpc"``; its entity paths end in it.
    index : int
        Position among the recording's runs (for fallback colours).
    """

    name: str
    index: int

    @property
    def parts(self) -> list[str]:
        return self.name.split("/")

    @property
    def plant(self) -> str:
        """The first key part when the key has two or more, else ``""``."""
        return self.parts[0] if len(self.parts) >= 2 else ""

    @property
    def controller(self) -> str:
        """The last key part, e.g. ``"mpc"``, ``"open_loop_motor"``, ``"best"``."""
        return self.parts[-1]

    @property
    def predicts(self) -> bool:
        """Whether the run's controller records predictions (its kind's ``predictions``:
        the MPC), so the prediction views are planned before its data arrives."""
        entry = _controller(self.controller)
        return bool(entry is not None and entry.predictions)

    @property
    def open_loop(self) -> bool:
        """Runs whose last key part starts with ``open_loop`` are open-loop tests."""
        return self.controller.startswith(_OPEN_LOOP)

    @property
    def group(self) -> str:
        """``"manoeuvre"`` for closed-loop runs, the test's name for open-loop ones."""
        return self.controller if self.open_loop else MANOEUVRE

    @property
    def label(self) -> str:
        """Name in the legends of its views: the controller (closed loop) or the plant."""
        if self.open_loop:
            return _plant_short(self.plant) if self.plant else self.name
        middle = "/".join(self.parts[1:-1])
        label = _controller_label(self.controller)
        return f"{middle} {label}" if middle else label

    @property
    def full_label(self) -> str:
        """Plant and controller, for views that mix plants (solver, errors)."""
        plant = _plant_short(self.plant)
        label = _controller_label(self.controller)
        if self.open_loop:
            label = test_title(self.controller)
        return f"{plant} {label}".strip()

    @property
    def colour(self) -> tuple[int, int, int]:
        """Closed loop: by controller, lighter on an approximate plant (the reduced process);
        open loop: by plant."""
        fallback = _FALLBACK_COLOURS[self.index % len(_FALLBACK_COLOURS)]
        if self.open_loop:
            plant = _plant(self.plant)
            return plant.colour if plant is not None else fallback
        controller = _controller(self.controller)
        role = next(
            (rgb for key, rgb in _ROLE_COLOURS.items() if self.controller.startswith(key)), None
        )
        base = controller.colour if controller is not None else role or fallback
        if _approximate(self.plant):
            r, g, b = (round(c + 0.45 * (255 - c)) for c in base)
            return (r, g, b)
        return base

    @property
    def colour_name(self) -> str:
        """The colour in words (for view names that replace a legend), or ""."""
        for rgb, word in _COLOUR_NAMES.items():
            if rgb == self.colour:
                return word
            if _approximate(self.plant) and not self.open_loop:
                light = tuple(round(c + 0.45 * (255 - c)) for c in rgb)
                if light == self.colour:
                    return f"light {word}"
        return ""

    @property
    def stroke(self) -> float:
        """Width factor of the run's beam lines: where plants share a beam view (open-loop
        tests) the FEM is drawn wider, under the reduced process."""
        return 2.0 if self.open_loop and _truth(self.plant) else 1.0

    @property
    def draw_order(self) -> float:
        """2-D draw order offset: the reduced process over the FEM."""
        return 0.5 if _approximate(self.plant) else 0.0

    @property
    def line_width(self) -> float:
        """Series line width, ui points: where plants share a plot (open-loop tests) the
        FEM is drawn wide and the reduced process thin on top of it, so both stay visible."""
        if self.open_loop and _truth(self.plant):
            return 3.0
        return 1.5


def plant_title(plant: str) -> str:
    """``"fem"`` -> ``"FEM truth"`` (its registry label); ``""`` -> ``""``."""
    entry = _plant(plant) if plant else None
    return entry.label if entry is not None else plant


def test_title(group: str) -> str:
    """``"open_loop_motor"`` -> ``"motor step"``."""
    rest = group.removeprefix(_OPEN_LOOP).strip("_")
    return f"{rest.replace('_', ' ')} step" if rest else "open loop"


def plant_order(plants: list[str]) -> list[str]:
    """Distinct plants, the truths (the FEM) first, the others in order of appearance."""
    seen = list(dict.fromkeys(plants))
    return sorted(seen, key=lambda p: (not _truth(p), seen.index(p)))
