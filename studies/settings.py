"""Frozen settings dataclasses: checked once when built, exact round trip through plain dicts.

Every part of a run's description (:mod:`studies.run`) and every kind's settings
(:mod:`studies.registry`) is a frozen dataclass with :class:`Settings` mixed in. It checks
its values in ``__post_init__`` (errors name the field: ``"p: must be an integer >= 1, got
0"``; the part that holds it prefixes its own key: ``"controller.p: ..."``), and reads and
writes the plain dicts of study files and result records: :meth:`Settings.from_dict`
refuses unknown keys, :meth:`Settings.to_dict` writes every field, tuples as lists, so
``from_dict(to_dict(x)) == x``. Dicts exist only at that boundary.

Each field may carry metadata (:func:`param`): its readable label and unit, shown by the
reports for a varied key, and the key it has in a file when that differs from its name.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator, Mapping
from typing import Any, TypeVar

from mpc.errors import InputError, InputTypeError, under

__all__ = ["FrozenDict", "Settings", "field_key", "field_label", "param", "plain"]

S = TypeVar("S", bound="Settings")


def param(label: str, unit: str = "", *, key: str | None = None) -> dict[str, Any]:
    """Field metadata: the readable ``label`` and ``unit`` of a setting (what a report
    shows for a varied key), and its ``key`` in a file when it is not the field's name."""
    return {"label": label, "unit": unit, "key": key}


def field_key(f: dataclasses.Field[Any]) -> str:
    """The key a field has in a file (its metadata ``key``, else its name)."""
    return f.metadata.get("key") or f.name


def field_label(f: dataclasses.Field[Any]) -> tuple[str, str]:
    """(label, unit) of a field from its metadata; (its name, "") without."""
    return f.metadata.get("label") or f.name, f.metadata.get("unit", "")


def plain(value: Any) -> Any:
    """A value as JSON and TOML types: settings and rigs as dicts, tuples as lists."""
    if isinstance(value, Settings) or hasattr(value, "to_dict"):
        return value.to_dict()
    if isinstance(value, Mapping):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [plain(v) for v in value]
    return value


class FrozenDict(Mapping[str, Any]):
    """A read-only, hashable, picklable mapping (a settings field that is a table)."""

    __slots__ = ("_data",)

    def __init__(self, data: Mapping[str, Any] | None = None) -> None:
        object.__setattr__(self, "_data", dict(data or {}))

    def __getitem__(self, key: str) -> Any:
        return self._data[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._data)

    def __len__(self) -> int:
        return len(self._data)

    def __hash__(self) -> int:
        return hash(tuple(self._data.items()))

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Mapping) and dict(self._data) == dict(other)

    def __repr__(self) -> str:
        return f"FrozenDict({self._data!r})"

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError("FrozenDict is read-only")

    def __reduce__(self) -> tuple[Any, ...]:
        return (FrozenDict, (self._data,))


class Settings:
    """Mixin of the frozen settings dataclasses (module docstring)."""

    def to_dict(self) -> dict[str, Any]:
        """Every field as plain values, under its file key."""
        return {
            field_key(f): plain(getattr(self, f.name))
            for f in dataclasses.fields(self)  # type: ignore[arg-type]
        }

    @classmethod
    def keys(cls) -> dict[str, str]:
        """File key -> field name of every field."""
        return {field_key(f): f.name for f in dataclasses.fields(cls)}  # type: ignore[arg-type]

    @classmethod
    def label(cls, key: str) -> tuple[str, str] | None:
        """(label, unit) of the field at file key ``key``; None if there is none."""
        for f in dataclasses.fields(cls):  # type: ignore[arg-type]
            if field_key(f) == key:
                return field_label(f)
        return None

    @classmethod
    def from_dict(
        cls: type[S], data: Any, path: str = "", *, ignore: frozenset[str] = frozenset()
    ) -> S:
        """Build from a (partial) plain dict; omitted keys take their defaults.

        Parameters
        ----------
        data : mapping
            File key -> value.
        path : str
            The dotted key of this table, prefixed to every error (``"controller"``).
        ignore : set of str
            Keys that belong to another part of the same table (another kind's settings),
            accepted and not used.

        Raises
        ------
        InputError
            ``"<path>.<key>: unknown key; expected one of [...]"`` for a key this class
            does not have, or the field's own error under ``path``.
        """
        where = f"{path}." if path else ""
        if not isinstance(data, Mapping):
            raise InputTypeError(f"{path or 'settings'}: must be a table, got {data!r}")
        keys = cls.keys()
        kwargs = {}
        for key, value in data.items():
            if key in keys:
                kwargs[keys[key]] = value
            elif key not in ignore:
                raise InputError(
                    f"{where}{key}: unknown key; expected one of {sorted({*keys, *ignore})}"
                )
        try:
            return cls(**kwargs)
        except InputError as err:
            raise (under(path, err) if path else err) from None

    def replace(self: S, **changes: Any) -> S:
        """A copy with some fields changed, checked again."""
        return dataclasses.replace(self, **changes)  # type: ignore[type-var]
