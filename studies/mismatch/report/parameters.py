"""The varied parameters of a study, as the report treats them: :func:`study_parameters`.

One :class:`Parameter` per varied key (grid keys first, then those the Monte Carlo block
samples), with its readable name and unit, its distinct values in the results table, its
*nominal value* (the study's base configuration: ``base`` in study.json; a relative error
the base leaves out is 0) and its kind: ``continuous`` (numbers with a non-integer among
them: a numeric axis), ``ordinal`` (integers: ordered categories) or ``categorical``
(anything else, in the order the study lists them). Relative errors
(``predictor.errors.*``) are displayed in %. A value a case leaves out (a ``truth.*`` key
of a results folder of an older format) is the base's: :func:`fill_defaults`.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any

import pandas as pd

from studies.mismatch.dataset import flat_config
from studies.run import key_label

__all__ = ["Parameter", "fill_defaults", "study_parameters"]

#: The nominal value of a key that neither the base nor the case gives (the paper rig's).
DEFAULT = "default"


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _short(value: Any) -> str:
    return f"{value:.4g}" if isinstance(value, float) else str(value)


@dataclass(frozen=True)
class Parameter:
    """One varied parameter of a study.

    Attributes
    ----------
    key : str
        The dotted case key (a column of the results table).
    name, unit : str
        Readable name and the unit of displayed values (``%`` for relative errors).
    kind : str
        ``"continuous"``, ``"ordinal"`` or ``"categorical"``.
    values : tuple
        Distinct values (sorted unless categorical), in case units.
    nominal : Any
        The base case's value.
    relative : bool
        A relative error, displayed times 100 in %.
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
        return f"{self.name} ({self.unit})" if self.unit else self.name

    def display(self, value: Any) -> float:
        """A numeric value in display units."""
        return float(value) * (100.0 if self.relative else 1.0)

    def format(self, value: Any, signed: bool = True) -> str:
        """A value with its unit: ``"-40 %"``, ``"0.5 s"``, ``"paper"``."""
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


def _nominals(table: pd.DataFrame, study: dict[str, Any]) -> dict[str, Any]:
    base = flat_config(study["base"])
    out = {}
    for key in study["varied_keys"]:
        value = base.get(key)
        out[key] = DEFAULT if value is None and key.startswith("truth.") else value
    return out


def fill_defaults(table: pd.DataFrame, study: dict[str, Any]) -> pd.DataFrame:
    """The table with missing values of varied ``truth.*`` keys set to the nominal's."""
    nominal = _nominals(table, study)
    missing = [k for k in study["varied_keys"] if k in table and table[k].isna().any()]
    if not missing or table.empty:
        return table
    table = table.copy()
    for key in missing:
        if key.startswith("truth."):
            filled = [nominal[key] if pd.isna(v) else v for v in table[key].tolist()]
            table[key] = pd.Series(filled, index=table.index, dtype=object)
    return table


def study_parameters(table: pd.DataFrame, study: dict[str, Any]) -> list[Parameter]:
    """The study's varied parameters with their values in ``table`` (after
    :func:`fill_defaults`), in the order of ``study["varied_keys"]``."""
    nominal = _nominals(table, study)
    params = []
    for key in study["varied_keys"]:
        listed = [json.dumps(v) if isinstance(v, list) else v for v in study["grid"].get(key, [])]
        observed = table[key].dropna().tolist() if key in table else []
        found: list[Any] = []
        for value in [*listed, *observed]:
            if value not in found:
                found.append(value)
        found = found or [nominal[key]]
        if all(_is_number(v) for v in found):
            kind = "ordinal" if all(isinstance(v, int) for v in found) else "continuous"
            found.sort()
        else:
            kind = "categorical"
        parts = key.split(".")
        relative = parts[:2] == ["predictor", "errors"] and len(parts) == 3
        name, unit = key_label(key) or (key, "")  # from the field that defines the key
        sampled = key not in study["grid"]
        values = tuple(found)
        params.append(Parameter(key, name, unit, kind, values, nominal[key], relative, sampled))
    return params
