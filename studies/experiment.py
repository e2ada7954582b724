"""The recommended open-loop tests of a rig, run on its FEM truth (docs/identification.md).

``python -m studies experiment --config truth.toml --out data.csv`` stands in for a real
rig: it plays the tests on :class:`fem_plant.FemPlant` of the rig file (with the rig's own
imperfections: amplifier dynamics I3, friction I4, gravity I5, film mechanics I6, the
sensor's input resistance I7), through the sampled loop's imperfections (a delay I1, the
ADCs' quantization I2) with seeded white measurement noise, and writes what a data
acquisition would record: the commands sent and the outputs read, as a measurement file
(:mod:`studies.measurement`).

The tests, back to back in one record, each ``duration`` s long (5 s by default: about 10
periods of the paper's first free-hub mode and 4 of its decay time constants at the hub's
``J / B_m``):

``motor``
    A motor voltage pulse of :data:`MOTOR_FRACTION` of the motor's limit, as long as half
    the first free-hub period of the rig file's model (0.27 s on the paper's rig), then
    0 V: the pulse moves the hub (inertia, friction, torque constant) and, being half a
    period long, puts the most energy a pulse of that height can into the first flexible
    mode; the free decay that follows shows its frequency and damping. A pulse rather than
    a held step keeps the hub's speed low (about 1 rad/s on the paper's rig), where the
    FEM's centrifugal stiffening, which the linear model lacks (docs/modeling.md N), is
    below 0.2 % of the first frequency.
``actuator``
    A step of the actuator's full limit, held for half the test, then back to 0 V: two
    steps of the film's moment excite the flexible modes (the second one strongly), and
    the hub's reaction and the sensor give the films' coefficients.
``chirp`` (optional)
    A motor chirp of :data:`CHIRP_FRACTION` of the motor's limit, its frequency swept
    logarithmically from 0.2 Hz to 1.5 times the second free-hub frequency (at most 0.4
    of the Nyquist frequency): a broadband check of the frequency response.

Default measurement noise (:data:`DEFAULT_NOISE`), an assumption for a rig read by a
16-bit +-10 V acquisition: 1 mV RMS on the encoder channel (2.5 mrad at the paper's
k_theta, a potentiometer's wiper noise and pickup) and 20 uV RMS on the film's channel
(a shielded, buffered piezo input), each followed by a 16-bit ADC over +-10 V and +-1 V
(the film's channel with a gain of 10 before it: steps of 0.31 mV and 31 uV).

The sensors of a rig's ``[[sensors]]`` (docs/rigs.md) are recorded too, each in its own
unit, with a default noise stated in the quantity it measures (:data:`SENSOR_NOISE`,
converted to its output by the sensor's own gain: :func:`default_noise`) and the
converter of :func:`default_quantizers`: a strain gauge 1 microstrain RMS (a bridge
amplifier's noise and pickup over the 50 Hz band), an accelerometer 0.01 m/s^2 RMS (about
1 mg: a MEMS or piezoelectric accelerometer's noise density of 150 ug/sqrt(Hz) over the
band), a tip position sensor 20 um RMS (an optical or laser triangulation sensor), a film
20 uV RMS (as ``v_oc``); each then through a 16-bit ADC over +-10 V (a film's over +-1 V,
as ``v_oc``'s). An encoder in counts has no noise and no ADC: it counts, and the loop
reads it in whole counts (:data:`studies.loop.ENCODER_QUANTIZER`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from fem_plant.errors import InputError
from fem_plant.rig import (
    AccelerometerSpec,
    EncoderSpec,
    FilmSensorSpec,
    RigSpec,
    SensorSpec,
    StrainGaugeSpec,
    TipPositionSpec,
)
from studies.measurement import Measurement, rig_signals, rig_units

__all__ = [
    "CHIRP_FRACTION",
    "DEFAULT_NOISE",
    "DEFAULT_QUANTIZER_BITS",
    "MOTOR_FRACTION",
    "SENSOR_ADC",
    "SENSOR_NOISE",
    "TESTS",
    "ExperimentSpec",
    "default_noise",
    "default_quantizers",
    "experiment_commands",
    "run_experiment",
]

#: The tests :func:`run_experiment` knows, in the order they are run.
TESTS: tuple[str, ...] = ("motor", "actuator", "chirp")
#: Motor pulse height, fraction of ``amplifier.motor_voltage_max`` (20 V on the paper's rig).
MOTOR_FRACTION = 0.2
#: Motor chirp amplitude, fraction of ``amplifier.motor_voltage_max``.
CHIRP_FRACTION = 0.2
#: White measurement noise, V RMS, by output name (module docstring).
DEFAULT_NOISE: dict[str, float] = {"v_theta": 1e-3, "v_oc": 2e-5}
#: The ADC of each output: (bits, lower V, upper V) (module docstring).
DEFAULT_QUANTIZER_BITS: dict[str, tuple[int, float, float]] = {
    "v_theta": (16, -10.0, 10.0),
    "v_oc": (16, -1.0, 1.0),
}
#: Default white noise of a ``[[sensors]]`` sensor by kind (``type``): (RMS, the unit of
#: the quantity it is stated in); :func:`default_noise` converts it to the sensor's output
#: with the sensor's own gain (module docstring: assumptions).
SENSOR_NOISE: dict[str, tuple[float, str]] = {
    "strain_gauge": (1e-6, "strain"),
    "accelerometer": (1e-2, "m/s^2"),
    "tip_position": (2e-5, "m"),
    "encoder": (0.0, "counts"),
    "piezo_film": (2e-5, "V"),
}
#: The ADC of a ``[[sensors]]`` sensor by kind: (bits, lower, upper) in its output unit;
#: none for an encoder (it counts; module docstring).
SENSOR_ADC: dict[str, tuple[int, float, float]] = {
    "strain_gauge": (16, -10.0, 10.0),
    "accelerometer": (16, -10.0, 10.0),
    "tip_position": (16, -10.0, 10.0),
    "piezo_film": (16, -1.0, 1.0),
}


def _sensor_gain(sensor: SensorSpec) -> float:
    """Output per unit of the quantity :data:`SENSOR_NOISE` states the sensor's noise in."""
    if isinstance(sensor, StrainGaugeSpec):
        return abs(sensor.bridge_gain * sensor.gauge_factor)  # V per unit strain
    if isinstance(sensor, AccelerometerSpec | TipPositionSpec):
        return abs(sensor.sensitivity)  # V per m/s^2, V per m
    if isinstance(sensor, EncoderSpec | FilmSensorSpec):
        return 1.0  # counts, V
    raise InputError(f"sensors: no default noise for a sensor of type {type(sensor).__name__}")


def default_noise(rig: RigSpec) -> dict[str, float]:
    """The default white-noise RMS of each of the rig's outputs, in the output's unit.

    :data:`DEFAULT_NOISE` for ``v_theta`` and ``v_oc``; for each sensor of
    ``rig.sensors``, :data:`SENSOR_NOISE` of its kind times its gain (a strain gauge:
    ``1e-6 |bridge_gain gauge_factor|`` V; an accelerometer ``0.01 |sensitivity|`` V; a tip
    position sensor ``2e-5 |sensitivity|`` V; a film 2e-5 V; an encoder 0 counts).
    """
    out = dict(DEFAULT_NOISE)
    for sensor in rig.sensors:
        out[sensor.name] = SENSOR_NOISE[sensor.kind][0] * _sensor_gain(sensor)
    return out


def default_quantizers(rig: RigSpec) -> dict[str, tuple[int, float, float]]:
    """The ADC of each of the rig's outputs: (bits, lower, upper) in the output's unit.

    :data:`DEFAULT_QUANTIZER_BITS` for ``v_theta`` and ``v_oc``, :data:`SENSOR_ADC` by
    kind for each sensor of ``rig.sensors`` (none for an encoder in counts, which the loop
    reads in whole counts).
    """
    out = dict(DEFAULT_QUANTIZER_BITS)
    for sensor in rig.sensors:
        if sensor.kind in SENSOR_ADC:
            out[sensor.name] = SENSOR_ADC[sensor.kind]
    return out


@dataclass(frozen=True)
class ExperimentSpec:
    """What :func:`run_experiment` runs; checked when built.

    Attributes
    ----------
    tests : tuple of str
        Which of :data:`TESTS` to run, in that order (default motor and actuator; the
        actuator's test is dropped on a rig without an actuator).
    duration : float
        Length of each test, s (5).
    Ts : float
        Sample time of the acquisition, s (0.01: G5).
    noise : dict[str, float] or None
        White noise RMS by output name, in the output's unit (V; counts for an encoder);
        None: :func:`default_noise`; ``{}``: none.
    quantize : bool
        Quantize each output with :func:`default_quantizers` (default True; an encoder in
        counts is read in whole counts either way).
    delay : float
        The loop's delay between the recorded command and its application, s (I1; 0).
    seed : int
        Seed of the noise (0).
    n_elements : int or None
        FEM elements (None: the plant's default).
    """

    tests: tuple[str, ...] = ("motor", "actuator")
    duration: float = 5.0
    Ts: float = 0.01
    noise: dict[str, float] | None = None
    quantize: bool = True
    delay: float = 0.0
    seed: int = 0
    n_elements: int | None = None

    def __post_init__(self) -> None:
        tests = tuple(self.tests)
        if not tests:
            raise InputError(f"tests: give at least one of {list(TESTS)}")
        unknown = [t for t in tests if t not in TESTS]
        if unknown:
            raise InputError(f"tests: unknown test(s) {unknown}; expected some of {list(TESTS)}")
        if len(set(tests)) != len(tests):
            raise InputError(f"tests: each test once, got {list(tests)}")
        object.__setattr__(self, "tests", tuple(t for t in TESTS if t in tests))
        for name in ("duration", "Ts"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and 0 < value < math.inf):
                raise InputError(f"{name}: must be a positive time in s, got {value!r}")
        if self.duration < 20 * self.Ts:
            raise InputError(
                f"duration: at least 20 samples of Ts = {self.Ts} s, got {self.duration} s"
            )
        if not (isinstance(self.delay, int | float) and 0 <= self.delay <= self.Ts):
            raise InputError(f"delay: must be in [0, Ts = {self.Ts}] s, got {self.delay!r}")
        if self.noise is not None:
            for name, value in self.noise.items():
                if not (isinstance(value, int | float) and 0 <= value < math.inf):
                    raise InputError(
                        f"noise.{name}: must be a non-negative RMS in the output's unit "
                        f"(V; counts for an encoder), got {value!r}"
                    )
        if isinstance(self.seed, bool) or not isinstance(self.seed, int | np.integer):
            raise InputError(f"seed: must be an integer, got {self.seed!r}")

    def noise_of(
        self, outputs: Sequence[str], defaults: dict[str, float] | None = None
    ) -> tuple[float, ...]:
        """The noise RMS of each output, in its unit (0 for one without a stated level).

        Parameters
        ----------
        outputs : sequence of str
            The plant's outputs.
        defaults : dict[str, float], optional
            The levels used when :attr:`noise` is None (:func:`default_noise` of the rig);
            default :data:`DEFAULT_NOISE`.
        """
        defaults = DEFAULT_NOISE if defaults is None else defaults
        levels = defaults if self.noise is None else self.noise
        unknown = [n for n in levels if n not in outputs and n not in defaults]
        if unknown:
            raise InputError(f"noise: unknown output(s) {unknown}; the rig has {list(outputs)}")
        return tuple(float(levels.get(n, 0.0)) for n in outputs)


def _first_free_frequencies(rig: RigSpec) -> np.ndarray:
    from reduced_model import AssumedModesModel

    return AssumedModesModel(rig, n_modes=3).natural_frequencies("free")


def experiment_commands(rig: RigSpec, spec: ExperimentSpec) -> tuple[np.ndarray, list[str]]:
    """The commands of the tests at the samples, and a description of each test.

    Returns
    -------
    u : ndarray, shape (K, 2)
        ``[v_m, v_p]`` at ``t_k = k Ts``, V, held over each sample (ZOH).
    described : list of str
        ``"name start-end s (what)"`` per test, as the file's ``tests`` note.
    """
    tests = [t for t in spec.tests if t != "actuator" or rig.has_actuator]
    if not tests:
        raise InputError("tests: the rig has no actuator, and no other test was asked for")
    n = round(spec.duration / spec.Ts)
    u = np.zeros((n * len(tests), 2))
    omega = _first_free_frequencies(rig)
    t = np.arange(n) * spec.Ts
    described = []
    for i, name in enumerate(tests):
        rows = slice(i * n, (i + 1) * n)
        start, end = i * n * spec.Ts, (i + 1) * n * spec.Ts
        if name == "motor":
            height = MOTOR_FRACTION * rig.amplifier.motor_voltage_max
            width = max(1, round(math.pi / omega[0] / spec.Ts))  # half a period
            u[rows.start : rows.start + width, 0] = height
            what = f"{height:g} V motor pulse for {width * spec.Ts:g} s"
        elif name == "actuator":
            height = rig.amplifier.piezo_voltage_max
            u[rows.start : rows.start + n // 2, 1] = height
            what = f"{height:g} V actuator step for {n // 2 * spec.Ts:g} s"
        else:
            amplitude = CHIRP_FRACTION * rig.amplifier.motor_voltage_max
            f0 = 0.2
            f1 = min(1.5 * omega[1] / (2 * math.pi), 0.4 / (2 * spec.Ts))
            span = t[-1]
            phase = 2 * math.pi * f0 * span / math.log(f1 / f0) * ((f1 / f0) ** (t / span) - 1)
            u[rows, 0] = amplitude * np.sin(phase)
            what = f"{amplitude:g} V motor chirp {f0:g}-{f1:.3g} Hz"
        described.append(f"{name} {start:g}-{end:g} s ({what})")
    return u, described


def run_experiment(rig: RigSpec, spec: ExperimentSpec | None = None) -> Measurement:
    """Run the tests on the rig's FEM truth and return what an acquisition records.

    Parameters
    ----------
    rig : RigSpec
        The truth's rig (its imperfections included).
    spec : ExperimentSpec, optional
        The tests, noise and loop; default :class:`ExperimentSpec`.

    Returns
    -------
    Measurement
        ``time`` and the commands ``v_m``, ``v_p`` (V) sent at each sample, the outputs
        the rig has (V; a sensor of ``rig.sensors`` in its unit, counts for an encoder) as
        read at each sample (through the sensor's input resistance, the noise and the
        ADCs), and notes naming the tests, the noise, the seed, the delay.
    """
    from fem_plant import FemPlant
    from studies.harness import OpenLoop, simulate
    from studies.loop import LoopOptions, Quantizer

    spec = ExperimentSpec() if spec is None else spec
    inputs, outputs = rig_signals(rig)
    u, described = experiment_commands(rig, spec)
    plant = FemPlant(rig) if spec.n_elements is None else FemPlant(rig, spec.n_elements)
    noise = spec.noise_of(plant.outputs, default_noise(rig))
    converters = default_quantizers(rig)
    quantizers = {}
    if spec.quantize:
        for name in plant.outputs:
            if name in converters:
                quantizers[name] = Quantizer.from_bits(*converters[name])
    loop = LoopOptions(delay=float(spec.delay), noise_std=noise, quantizers=quantizers)
    k_total = u.shape[0]

    def command(t: float) -> np.ndarray:
        return u[min(round(t / spec.Ts), k_total - 1)]

    run = simulate(
        plant,
        OpenLoop(command, spec.Ts),
        np.zeros(len(plant.outputs)),
        k_total * spec.Ts,
        spec.Ts,
        loop=loop,
        seed=int(spec.seed),
    )
    if run.error is not None:
        raise InputError(f"the experiment's FEM run failed: {run.error}")
    signals: dict[str, np.ndarray] = {}
    for j, name in enumerate(run.inputs):
        if name in inputs:
            signals[name] = run.command[:, j]
    for j, name in enumerate(run.outputs):
        if name in outputs:
            signals[name] = run.measurement[:, j]
    units = rig_units(rig)
    noise_text = ", ".join(
        f"{n}={v:g} {units.get(n, 'V')}" for n, v in zip(plant.outputs, noise, strict=True)
    )
    adc = ", ".join(
        f"{n}={b} bit over [{lo:g}, {hi:g}] {units.get(n, 'V')}"
        for n, (b, lo, hi) in converters.items()
        if n in quantizers
    )
    counted = [s.name for s in rig.sensors if isinstance(s, EncoderSpec)]
    if counted:
        adc = ", ".join(filter(None, [adc, *(f"{n}=whole counts" for n in counted)]))
    notes = {
        "source": "python -m studies experiment: the FEM truth of the rig file",
        "tests": ", ".join(described),
        "delay": repr(float(spec.delay)),
        "noise_std": noise_text,
        "quantizers": adc or "none",
        "seed": str(int(spec.seed)),
    }
    return Measurement(run.sample_time, signals, {n: units[n] for n in signals}, notes)
