"""The varied parameters of a study, as the report treats them.

:func:`study_parameters` gives one :class:`Parameter` per varied key of a study (grid
keys first, then those the Monte Carlo block samples), with its readable name and unit,
its distinct values over the results, its nominal value and its kind: ``continuous``
(numbers with a non-integer among them: a numeric axis), ``ordinal`` (integers: ordered
categories) or ``categorical`` (anything else: categories in the order the study lists
them). Relative errors (``predictor.errors.*``) are displayed in %.

The *nominal values* of the varied parameters are those of the study's base case
(relative errors: 0); a key a configuration leaves out takes its default (0 for a
relative error, the paper rig's value for ``truth.*``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cache
from typing import Any

from studies.mismatch.report._format import _hashable, _is_number, _short
from studies.mismatch.spec import StudySpec

_ERROR_NAMES: dict[str, str] = {
    "bending_stiffness": "EI error",
    "beam_density": "beam density error",
    "hub_inertia": "J_h error",
    "hub_friction": "B_m error",
    "torque_constant": "k_u error",
    "encoder_gain": "encoder gain error",
    "damping_ratio": "damping ratio error",
    "actuator_coefficient": "actuator coefficient error",
    "sensor_coefficient": "sensor coefficient error",
}
#: Dotted key -> (readable name, unit).
_KEY_NAMES: dict[str, tuple[str, str]] = {
    "predictor.n_modes": ("predictor modes", ""),
    "predictor.coupling": ("predictor coupling (E1)", ""),
    "predictor.damping": ("predictor damping model (G7)", ""),
    "predictor.tip_mass": ("tip mass assumed by the predictor", "kg"),
    "truth.tip_mass": ("tip mass on the truth", "kg"),
    "truth.damping_ratio": ("truth damping ratio", ""),
    "plant": ("truth plant", ""),
    "process_modes": ("modes of the reduced truth", ""),
    "fem_elements": ("FEM elements", ""),
    "controller.kind": ("controller", ""),
    "controller.Ts": ("sample time Ts", "s"),
    "controller.p": ("prediction horizon p", "samples"),
    "controller.m": ("control horizon m", "samples"),
    "controller.output_weights": ("output weights", ""),
    "controller.move_weights": ("move weights", ""),
    "manoeuvre.set_point_deg": ("set point", "deg"),
    "manoeuvre.duration": ("duration", "s"),
    "manoeuvre.move_time": ("move time", "s"),
    "manoeuvre.noise_std": ("sensor noise std [v_theta, v_oc]", "V"),
    "manoeuvre.seed": ("noise seed", ""),
}

_MISSING = object()


@dataclass(frozen=True)
class Parameter:
    """One varied parameter of a study, as the report treats it.

    Attributes
    ----------
    key : str
        The dotted case key, e.g. ``"predictor.errors.bending_stiffness"``.
    name : str
        Readable name, e.g. ``"EI error"``.
    unit : str
        Unit of the displayed value (``"%"`` for relative errors, shown times 100).
    kind : str
        ``"continuous"`` (numbers with a non-integer among them: a numeric axis),
        ``"ordinal"`` (integers: ordered categories) or ``"categorical"`` (anything else:
        categories in the order the study lists them).
    values : tuple
        Distinct values over the cases (sorted unless categorical), in case units.
    nominal : Any
        The base case's value (relative errors: 0.0).
    relative : bool
        A relative error (``predictor.errors.*``), displayed in %.
    sampled : bool
        Drawn by the Monte Carlo block (not a grid key).
    """

    key: str
    name: str
    unit: str
    kind: str
    values: tuple[Any, ...]
    nominal: Any
    relative: bool
    sampled: bool

    @property
    def ordered(self) -> bool:
        """Values have an order (continuous or ordinal)."""
        return self.kind != "categorical"

    @property
    def axis_label(self) -> str:
        """Axis label with unit."""
        return f"{self.name} ({self.unit})" if self.unit else self.name

    def display(self, value: Any) -> float:
        """A numeric value in display units (times 100 for relative errors)."""
        return float(value) * (100.0 if self.relative else 1.0)

    def format(self, value: Any, signed: bool = True) -> str:
        """A value as text with its unit, e.g. ``"-40 %"``, ``"0.5 s"``, ``"paper"``."""
        if not _is_number(value):
            return _short(value)
        if self.relative:
            text = f"{self.display(value):+.3g}" if signed and value != 0 else f"{value * 100:.3g}"
            return f"{text} %"
        return f"{_short(value)} {self.unit}".strip() if self.unit else _short(value)

    def position(self, value: Any) -> float:
        """Position on a plot axis: the display value, or the category index."""
        if self.kind == "continuous":
            return self.display(value)
        return float(self.values.index(value))


def _get_path(config: dict[str, Any], dotted: str) -> Any:
    node: Any = config
    for part in dotted.split("."):
        if not isinstance(node, dict) or part not in node:
            return _MISSING
        node = node[part]
    return node


@cache
def _paper_rig() -> Any:
    from fem_plant.rig import RigSpec

    return RigSpec.paper()


def _value_of(config: dict[str, Any], key: str) -> Any:
    """A varied key's value in a case configuration (defaults filled in)."""
    value = _get_path(config, key)
    if value is not _MISSING:
        return _hashable(value)
    parts = key.split(".")
    if parts[:2] == ["predictor", "errors"]:
        return 0.0
    if parts[0] == "truth" and len(parts) > 1:
        try:
            node: Any = _paper_rig().replace(**config.get("truth", {}))
        except (TypeError, ValueError):
            node = _paper_rig()
        for part in parts[1:]:
            node = getattr(node, part, None)
        return _hashable(node)
    return None


def _name_unit(key: str) -> tuple[str, str, bool]:
    parts = key.split(".")
    if parts[:2] == ["predictor", "errors"] and len(parts) == 3:
        return _ERROR_NAMES.get(parts[2], f"{parts[2]} error"), "%", True
    name, unit = _KEY_NAMES.get(key, (key, ""))
    return name, unit, False


def study_parameters(spec: StudySpec, results: Sequence[dict[str, Any]]) -> list[Parameter]:
    """The study's varied parameters with their values over ``results``.

    Parameters
    ----------
    spec : StudySpec
        The study.
    results : sequence of dict
        Case results (:func:`studies.mismatch.run_case`), each with its ``config``.

    Returns
    -------
    list of Parameter
        In the order of ``spec.varied_keys`` (grid first).
    """
    params = []
    for key in spec.varied_keys:
        nominal = _value_of(spec.base, key)
        found: list[Any] = []
        listed = [_hashable(v) for v in spec.grid.get(key, [])]
        observed = [_value_of(r.get("config", {}), key) for r in results]
        for value in [*listed, *observed]:
            if value not in found:
                found.append(value)
        if not found:
            found = [nominal]
        if all(_is_number(v) for v in found):
            kind = "ordinal" if all(isinstance(v, int) for v in found) else "continuous"
            found.sort()
        else:
            kind = "categorical"
        name, unit, relative = _name_unit(key)
        params.append(
            Parameter(
                key=key,
                name=name,
                unit=unit,
                kind=kind,
                values=tuple(found),
                nominal=nominal,
                relative=relative,
                sampled=key not in spec.grid,
            )
        )
    return params
