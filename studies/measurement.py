"""Measurement files: the time series of a rig's own tests, as a data acquisition writes them.

A measurement file is a CSV text file (docs/identification.md, "The measurement file"):

.. code-block:: text

    # flexlink-mpc measurement file
    # tests: motor_pulse 0-5 s, actuator_step 5-10 s
    # delay: 0.002
    # units: time=s, v_m=V, v_p=V, v_theta=V, v_oc=V
    time,v_m,v_p,v_theta,v_oc
    0.0,0.0,0.0,0.0,0.0
    0.01,20.0,0.0,1.2e-05,-3.1e-05
    ...

* ``#`` lines before the header are comments; a comment ``# key: value`` is a note
  (:attr:`Measurement.notes`). The note ``units`` is required: one ``name=unit`` per column.
* The header row names the columns: ``time`` first, then one column per signal, named as
  in the project (the inputs ``v_m``, ``v_p``, the outputs ``v_theta``, ``v_oc`` and any
  other output a rig has: ``plant.outputs``). The inputs are what the acquisition sent (the
  commands), the outputs what it read.
* Rows are samples at a uniform sample time; an empty field or ``nan`` is a gap.

:func:`read_measurement` checks a file before any fit and names the problem:
a missing column, a unit other than the one expected, a time that does not increase or
is not uniform (:data:`TIME_TOLERANCE` of the sample time), gaps (which column, from when
to when) and an input that is constant over the whole record (it excites nothing).
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fem_plant.errors import InputError
from fem_plant.rig import INPUT_NAMES, OUTPUT_NAMES, RigSpec

__all__ = [
    "EXPECTED_UNITS",
    "TIME_TOLERANCE",
    "Measurement",
    "MeasurementError",
    "note_number",
    "optional_signals",
    "read_measurement",
    "rig_signals",
    "rig_units",
    "write_measurement",
]

#: The unit each known column must be in (SI; the project's signals are voltages, C2).
EXPECTED_UNITS: dict[str, str] = {
    "time": "s",
    "v_m": "V",
    "v_p": "V",
    "v_theta": "V",
    "v_oc": "V",
    "theta": "rad",
    "theta_rate": "rad/s",
    "tip_deflection": "m",
}

#: How far a sample time may be from the uniform grid ``t_0 + k Ts``, as a fraction of Ts.
#: A fit at one sample time (the model's ZOH discretization) needs uniform samples; 0.1 %
#: of Ts admits time stamps written with a few significant digits fewer than the double,
#: and refuses dropped or doubled samples (an error of a whole Ts) and a drifting clock.
TIME_TOLERANCE = 1e-3

_MAGIC = "flexlink-mpc measurement file"


class MeasurementError(InputError):
    """A measurement file that cannot be used as it is; the message names the problem.

    An :class:`~fem_plant.errors.InputError`, so also a :class:`ValueError`.
    """


@dataclass(frozen=True)
class Measurement:
    """A record of a rig's tests: uniform samples of named signals; checked when built.

    Attributes
    ----------
    time : ndarray, shape (N,)
        Sample instants, s, increasing and uniform (:data:`TIME_TOLERANCE`).
    signals : dict[str, ndarray of shape (N,)]
        One column per signal, in its unit of :attr:`units` (the inputs: the commands sent,
        V; the outputs: what was read, V). NaN marks a gap (refused by
        :func:`read_measurement` for the signals it needs).
    units : dict[str, str]
        Unit of each signal (and of ``time``).
    notes : dict[str, str]
        The file's ``# key: value`` comments (``tests``, ``delay``, ``noise_std``, ...).
    """

    time: np.ndarray
    signals: Mapping[str, np.ndarray]
    units: Mapping[str, str] = field(default_factory=dict)
    notes: Mapping[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        time = np.array(self.time, dtype=float)
        if time.ndim != 1 or time.size < 2:
            raise MeasurementError(f"time: must be a 1-D array of >= 2 samples, got {time.shape}")
        signals: dict[str, np.ndarray] = {}
        for name, value in self.signals.items():
            if name == "time":
                raise MeasurementError("signals: 'time' is not a signal")
            column = np.array(value, dtype=float)
            if column.shape != time.shape:
                raise MeasurementError(
                    f"{name}: has {column.shape} samples, time has {time.shape}"
                )
            column.setflags(write=False)
            signals[name] = column
        time.setflags(write=False)
        units = {"time": "s", **{n: EXPECTED_UNITS.get(n, "") for n in signals}, **self.units}
        object.__setattr__(self, "time", time)
        object.__setattr__(self, "signals", signals)
        object.__setattr__(self, "units", units)
        object.__setattr__(self, "notes", {str(k): str(v) for k, v in self.notes.items()})

    @property
    def Ts(self) -> float:
        """Sample time, s: ``(t_last - t_first) / (N - 1)``."""
        return float((self.time[-1] - self.time[0]) / (self.time.size - 1))

    @property
    def names(self) -> tuple[str, ...]:
        """The signal columns, in file order (``time`` not included)."""
        return tuple(self.signals)

    def array(self, names: Sequence[str]) -> np.ndarray:
        """The columns ``names`` as one array, shape (N, len(names))."""
        return np.column_stack([self.signals[n] for n in names])

    def segments(self) -> list[tuple[str, float, float]]:
        """The tests of the ``tests`` note as (name, start s, end s); [] without one."""
        text = self.notes.get("tests", "").strip()
        out: list[tuple[str, float, float]] = []
        for part in filter(None, (p.strip() for p in text.split(","))):
            try:
                name, span = part.split()[:2]
                start, end = (float(v) for v in span.removesuffix("s").split("-"))
            except ValueError:
                return []
            out.append((name, start, end))
        return out


def rig_signals(rig: RigSpec) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """The inputs and outputs a rig has (what its measurement file must hold).

    The plants' names (``plant.inputs``, ``plant.outputs``; the paper's rig:
    ``(v_m, v_p)``, ``(v_theta, v_oc)``) less those of a film the rig lacks (C4): ``v_p``
    without an actuator, ``v_oc`` without a sensor.

    Returns
    -------
    inputs, outputs : tuple of str
    """
    from reduced_model import AssumedModesModel, LinearPlant

    # the names of a plant of this rig (not a copy of them: a rig with more sensors has
    # more outputs)
    plant = LinearPlant(AssumedModesModel(rig, 1))
    inputs = tuple(getattr(plant, "inputs", INPUT_NAMES))
    outputs = tuple(getattr(plant, "outputs", OUTPUT_NAMES))
    absent = set()
    if not rig.has_actuator:
        absent.add("v_p")
    if not rig.has_sensor:
        absent.add("v_oc")
    return (
        tuple(n for n in inputs if n not in absent),
        tuple(n for n in outputs if n not in absent),
    )


def optional_signals(rig: RigSpec) -> tuple[str, ...]:
    """The signals of :func:`rig_signals` a record of the rig may lack.

    ``v_theta`` on a rig with an encoder in counts (``[[sensors]]`` of type
    ``encoder``): the counts read the hub angle, and a rig whose angle is read by the
    encoder alone (the SRV02's) has no analog angle signal to record; the rig file's
    ``encoder_gain`` is then a placeholder. Every other signal is required.
    """
    if any(s.kind == "encoder" for s in rig.sensors):
        return ("v_theta",)
    return ()


def rig_units(rig: RigSpec) -> dict[str, str]:
    """The unit each of the rig's signals (:func:`rig_signals`) is recorded in.

    The inputs and the paper's outputs in V (:data:`EXPECTED_UNITS`); a sensor of the
    rig's ``[[sensors]]`` in its own unit (``RigSpec.output_units``: V for a strain
    gauge's bridge, an accelerometer, a tip position sensor and a film, ``counts`` for an
    encoder in counts; docs/rigs.md).

    Returns
    -------
    dict[str, str]
        Signal name -> unit, for every name of :func:`rig_signals`.
    """
    inputs, outputs = rig_signals(rig)
    own = rig.output_units
    return {
        **{n: EXPECTED_UNITS.get(n, "V") for n in inputs},
        **{n: EXPECTED_UNITS.get(n, own.get(n, "V")) for n in outputs},
    }


def write_measurement(path: str | Path, data: Measurement) -> Path:
    """Write ``data`` as a measurement file (module docstring); returns the path.

    Numbers are written with ``repr`` (the shortest text that reads back to the same
    double), so :func:`read_measurement` returns the same values bit for bit.
    """
    path = Path(path)
    lines = [f"# {_MAGIC}\n"]
    for key, value in data.notes.items():
        if key != "units":
            lines.append(f"# {key}: {value}\n")
    names = ("time", *data.names)
    lines.append("# units: " + ", ".join(f"{n}={data.units.get(n, '')}" for n in names) + "\n")
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(names)
    columns = [data.time, *(data.signals[n] for n in data.names)]
    for row in zip(*columns, strict=True):
        writer.writerow(["" if math.isnan(v) else repr(float(v)) for v in row])
    path.write_text("".join(lines) + buffer.getvalue(), encoding="utf-8")
    return path


def read_measurement(
    path: str | Path,
    inputs: Sequence[str] = INPUT_NAMES,
    outputs: Sequence[str] = OUTPUT_NAMES,
    *,
    units: Mapping[str, str] | None = None,
    optional: Sequence[str] = (),
    require_excitation: bool = True,
) -> Measurement:
    """Read and check a measurement file (module docstring).

    Parameters
    ----------
    path : str or Path
        The CSV file.
    inputs, outputs : sequence of str
        The signals the rig has (:func:`rig_signals`), which the file must hold, in the
        units of ``units``. Other columns are kept unchecked.
    units : mapping of str to str, optional
        The unit each signal must be in (:func:`rig_units`: ``counts`` for an encoder in
        counts); a signal not in it must be in its unit of :data:`EXPECTED_UNITS`, if it
        has one there.
    optional : sequence of str
        Signals of ``inputs`` and ``outputs`` the file may lack (:func:`optional_signals`);
        checked like the others when present.
    require_excitation : bool, default True
        Refuse an input that is constant over the whole record: it excites nothing, so
        what it drives (the motor's torque constant, a film's coefficient) cannot be
        identified from the file.

    Returns
    -------
    Measurement

    Raises
    ------
    MeasurementError
        Naming the file and the problem: no header or ``# units:`` line, a missing column,
        a wrong unit (and the unit expected), a non-numeric field (row and column), a time
        that does not increase or is not uniform (where, and the tolerance), NaN gaps (in
        which column, from when to when), a constant input.
    """
    path = Path(path)
    where = str(path)
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise MeasurementError(f"{where}: not a text (UTF-8) CSV file") from None
    notes: dict[str, str] = {}
    body: list[str] = []
    header_line = 0
    for number, line in enumerate(text.splitlines(), start=1):
        stripped = line.strip()
        if not body and (not stripped or stripped.startswith("#")):
            comment = stripped.lstrip("#").strip()
            if ":" in comment:
                key, value = comment.split(":", 1)
                notes[key.strip()] = value.strip()
            continue
        if not body:
            header_line = number
        if stripped:
            body.append(line)
    if not body:
        raise MeasurementError(f"{where}: no header row and no samples")
    rows = list(csv.reader(body))
    header = [h.strip() for h in rows[0]]
    if not header or header[0] != "time":
        raise MeasurementError(
            f"{where}: the first column must be 'time' (in s), got {header[0] if header else ''!r}"
        )
    if len(set(header)) != len(header):
        twice = sorted({h for h in header if header.count(h) > 1})
        raise MeasurementError(f"{where}: column(s) {twice} appear more than once")
    needed = [n for n in (*inputs, *outputs) if n in header or n not in optional]
    missing = [n for n in needed if n not in header]
    if missing:
        raise MeasurementError(
            f"{where}: missing column(s) {missing}: the rig has the signals {needed} "
            f"(the file has {header[1:]})"
        )
    units_of = {**EXPECTED_UNITS, **({} if units is None else dict(units)), "time": "s"}
    units = _units(where, notes, header)
    for name in ("time", *needed):
        expected = units_of.get(name)
        if expected is not None and units[name] != expected:
            raise MeasurementError(
                f"{where}: column {name!r} is in {units[name]!r}; expected {expected!r} "
                f"(SI: convert it, e.g. mV / 1000, deg * pi / 180, ms / 1000)"
            )
    samples = rows[1:]
    if len(samples) < 2:
        raise MeasurementError(f"{where}: needs at least 2 samples, got {len(samples)}")
    values = np.empty((len(samples), len(header)))
    for i, row in enumerate(samples):
        if len(row) != len(header):
            raise MeasurementError(
                f"{where}: line {header_line + 1 + i} has {len(row)} fields, the header "
                f"{len(header)}"
            )
        for j, item in enumerate(row):
            item = item.strip()
            try:
                values[i, j] = float(item) if item else math.nan
            except ValueError:
                raise MeasurementError(
                    f"{where}: line {header_line + 1 + i}, column {header[j]!r}: "
                    f"not a number: {item!r}"
                ) from None
    time = values[:, 0]
    _check_time(where, time)
    for j, name in enumerate(header[1:], start=1):
        if name in needed:
            _check_gaps(where, name, time, values[:, j])
    if require_excitation:
        for name in inputs:
            column = values[:, header.index(name)]
            if np.ptp(column) == 0.0:
                raise MeasurementError(
                    f"{where}: input {name!r} is constant ({column[0]:g} "
                    f"{units[name]}) over the whole record: it excites nothing, so what it "
                    "drives cannot be identified; record a test that steps it (python -m "
                    "studies experiment), or describe a rig without it"
                )
    signals = {name: values[:, j] for j, name in enumerate(header) if j > 0}
    return Measurement(time, signals, units, notes)


def _units(where: str, notes: dict[str, str], header: list[str]) -> dict[str, str]:
    """The ``# units:`` note as name -> unit, one per column."""
    example = ", ".join(f"{n}={EXPECTED_UNITS.get(n, '?')}" for n in header)
    if "units" not in notes:
        raise MeasurementError(
            f"{where}: no '# units:' comment before the header; add one, e.g. "
            f"'# units: {example}'"
        )
    units: dict[str, str] = {}
    for part in filter(None, (p.strip() for p in notes["units"].split(","))):
        name, sep, unit = part.partition("=")
        if not sep:
            raise MeasurementError(
                f"{where}: '# units:' entry {part!r} is not name=unit (e.g. '# units: {example}')"
            )
        units[name.strip()] = unit.strip()
    unitless = [n for n in header if n not in units]
    if unitless:
        raise MeasurementError(
            f"{where}: '# units:' gives no unit for column(s) {unitless} (e.g. '# units: "
            f"{example}')"
        )
    return units


def _check_time(where: str, time: np.ndarray) -> None:
    bad = np.flatnonzero(~np.isfinite(time))
    if bad.size:
        raise MeasurementError(
            f"{where}: time has {bad.size} missing or non-finite value(s), the first at "
            f"sample {bad[0]}"
        )
    step = np.diff(time)
    back = np.flatnonzero(step <= 0.0)
    if back.size:
        k = back[0]
        raise MeasurementError(
            f"{where}: time is not increasing: {time[k + 1]!r} s after {time[k]!r} s "
            f"(samples {k} and {k + 1}; {back.size} such place(s)); sort the rows or remove "
            "repeated samples"
        )
    ts = (time[-1] - time[0]) / (time.size - 1)
    off = np.abs(time - (time[0] + ts * np.arange(time.size)))
    k = int(np.argmax(off))
    if off[k] > TIME_TOLERANCE * ts:
        irregular = step[np.argmax(np.abs(step - ts))]
        raise MeasurementError(
            f"{where}: time is not uniform: sample {k} at {time[k]!r} s is {off[k]:.3g} s "
            f"off the grid of the mean sample time {ts:.6g} s (tolerance "
            f"{TIME_TOLERANCE:g} Ts = {TIME_TOLERANCE * ts:.3g} s; a step of {irregular:.6g} s "
            "is in the record): the fit needs one sample time; resample the record or "
            "split it where samples were dropped"
        )


def _check_gaps(where: str, name: str, time: np.ndarray, column: np.ndarray) -> None:
    bad = ~np.isfinite(column)
    if not bad.any():
        return
    edges = np.diff(np.concatenate([[0], bad.astype(int), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
    spans = [f"{time[a]:.6g}-{time[b]:.6g} s" for a, b in zip(starts, ends, strict=True)]
    shown = ", ".join(spans[:3]) + (f" and {len(spans) - 3} more" if len(spans) > 3 else "")
    raise MeasurementError(
        f"{where}: column {name!r} has {int(bad.sum())} missing or non-finite sample(s) "
        f"in {len(spans)} gap(s): {shown}; the fit needs every sample: cut the record or "
        "repeat the test"
    )


def _parse_number(where: str, key: str, text: str) -> float:
    try:
        return float(text.split()[0])
    except (ValueError, IndexError):
        raise MeasurementError(f"{where}: note {key!r} is not a number: {text!r}") from None


def note_number(data: Measurement, key: str, default: float) -> float:
    """A numeric note (``# delay: 0.002``), or ``default`` when the file has none."""
    if key not in data.notes:
        return default
    return _parse_number("measurement", key, data.notes[key])
