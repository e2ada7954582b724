"""Identification on rigs with sensor arrays (issue 23 with issue 20's sensors): the
experiment records each sensor in its unit with its default noise, the file is checked
for its columns and units, and the grey-box fit recovers a film-less rig read by a root
strain gauge (or a tip accelerometer) and an encoder in counts from the FEM truth."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from fem_plant.errors import InputError
from fem_plant.rig import (
    TYPICAL_AMPLIFIER_DYNAMICS,
    AccelerometerSpec,
    EncoderSpec,
    RigSpec,
    StrainGaugeSpec,
)
from studies.cli import main
from studies.experiment import ExperimentSpec, default_noise, run_experiment
from studies.identification import fem_free_modes, identify, rig_value
from studies.measurement import read_measurement, rig_signals, rig_units, write_measurement

GAUGE = StrainGaugeSpec(name="strain_root", position=0.005, gauge_length=0.006, bridge_gain=250.0)
ACCELEROMETER = AccelerometerSpec(name="a_tip")
ENCODER = EncoderSpec(name="theta_counts", counts_per_rev=4096)


def _sheet(*sensors: object) -> RigSpec:
    """The paper's rig without films, read by ``sensors`` and the encoder, with the typical
    amplifier (1 ms lag and 1e4 V/s slew on the motor, I3)."""
    return RigSpec.paper().replace(
        actuator=None, sensor=None, sensors=[*sensors, ENCODER],
        amplifier=TYPICAL_AMPLIFIER_DYNAMICS,
    )  # fmt: skip


def _truth(sheet: RigSpec) -> RigSpec:
    """Off the data sheet as issue 23's study: modulus -20 %, damping 3x, hub inertia +40 %."""
    return sheet.replace(
        beam={"youngs_modulus": 0.8 * 6.9e10}, damping_ratio=0.03, hub={"inertia": 0.196}
    )


def test_the_experiment_records_each_sensor_in_its_unit_with_its_default_noise() -> None:
    rig = _sheet(GAUGE, ACCELEROMETER)
    # the stated assumptions (studies.experiment.SENSOR_NOISE): 1 microstrain through the
    # bridge (250 V x GF 2.0 = 500 V per unit strain), 0.01 m/s^2 at 1 V per m/s^2; an
    # encoder counts (no noise: its whole counts are its quantization)
    noise = default_noise(rig)
    assert noise["strain_root"] == pytest.approx(1e-6 * 250.0 * 2.0)
    assert noise["a_tip"] == pytest.approx(1e-2)
    assert noise["theta_counts"] == 0.0
    assert rig_signals(rig) == (("v_m",), ("v_theta", "strain_root", "a_tip", "theta_counts"))
    data = run_experiment(rig, ExperimentSpec(seed=1))
    assert data.units == {
        "time": "s", "v_m": "V", "v_theta": "V", "strain_root": "V", "a_tip": "V",
        "theta_counts": "counts",
    }  # fmt: skip
    counts = data.signals["theta_counts"]
    assert np.array_equal(counts, np.round(counts)) and np.ptp(counts) > 50
    # the gauge's record is its signal with the stated noise: over the last 2 s the first
    # mode has decayed to a few mV, whose third difference ((omega Ts)^3 A, about 3 uV) is
    # below 1 % of the noise's, so that is the noise (0.5 mV; the ADC's 0.31 mV step
    # adds 0.09 mV RMS)
    tail = data.signals["strain_root"][-200:]
    d3 = np.diff(tail, n=3)
    assert np.std(d3) / math.sqrt(20) == pytest.approx(noise["strain_root"], rel=0.25)
    assert "strain_root=0.0005 V" in data.notes["noise_std"]
    assert "theta_counts=whole counts" in data.notes["quantizers"]


@pytest.fixture(scope="module")
def gauge_fits() -> list[tuple[RigSpec, object]]:
    sheet = _sheet(GAUGE)
    truth = _truth(sheet)
    out = []
    for seed in (0, 1):
        data = run_experiment(truth, ExperimentSpec(seed=seed, delay=0.002))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # k_u and B_m correlate (a pulse; expected)
            out.append((truth, identify(data, sheet)))
    return out


def test_a_film_less_rig_with_a_root_gauge_recovers_the_modulus_and_the_hub(
    gauge_fits,
) -> None:
    # Reference: the FEM truth the data came from (E -20 %, zeta 3x, J_h +40 %, the
    # typical motor amplifier, a 2 ms delay, 16-bit ADCs, the default noise), fitted with
    # the default model (the static correction on, the gauge's included). Tolerances:
    # issue 23's targets (0.5 % on the first two free-hub frequencies, 10 % on zeta_1, 2 %
    # on J_h and B_m) and 0.5 % on E, about twice the worst of 20 draws
    # (docs/identification.md: E 0.21 %, J_h 1.21 %); every 95 % interval holds the truth
    # on these seeds.
    truth = gauge_fits[0][0]
    w_true, z_true = fem_free_modes(truth)
    for _, fit in gauge_fits:
        assert fit.settings["static_correction"] is True
        names = [p.name for p in fit.parameters]
        assert "offset.strain_root" in names and "offset.theta_counts" not in names
        w, z = fem_free_modes(fit.rig)
        assert np.all(np.abs(w[:2] / w_true[:2] - 1) < 0.005), w[:2] / w_true[:2] - 1
        assert abs(z[0] / z_true[0] - 1) < 0.10
        assert abs(fit.value("beam.youngs_modulus") / truth.beam.youngs_modulus - 1) < 0.005
        for name in ("hub.inertia", "hub.friction"):
            assert abs(fit.value(name) / rig_value(truth, name) - 1) < 0.02, name
        for i, p in enumerate(fit.parameters):
            value = 0.0 if p.name.startswith("offset.") else rig_value(truth, p.name)
            assert fit.lower[i] <= value <= fit.upper[i], (p.name, fit.lower[i], fit.upper[i])
        # every output predicted: residuals at their noise (the gauge 0.5 mV, the
        # encoder's whole counts 1 / sqrt(12) = 0.29 counts), not at their signal
        assert fit.residual_rms["strain_root"] < 1.1 * 5e-4
        assert fit.residual_rms["theta_counts"] < 1.1 / math.sqrt(12)
        assert fit.settings["residual_variance"] == pytest.approx(1.0, abs=0.1)


def test_the_gauge_carries_the_beam() -> None:
    # Without the gauge's column in the fit (v_theta and the counts only) the same record
    # determines the modulus less well: a relative standard error of 0.21 % against
    # 0.090 % with it (seed 0), so the fit reads the beam by the gauge, not by the hub's
    # angle alone. The bound, 2x, leaves room for the seed.
    sheet = _sheet(GAUGE)
    data = run_experiment(_truth(sheet), ExperimentSpec(seed=0, delay=0.002))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with_gauge = identify(data, sheet)
        without = identify(data, _sheet().replace(amplifier=sheet.amplifier))
    i = [p.name for p in with_gauge.parameters].index("beam.youngs_modulus")
    j = [p.name for p in without.parameters].index("beam.youngs_modulus")
    assert without.std_log[j] > 2 * with_gauge.std_log[i], (without.std_log[j], with_gauge)


def test_a_tip_accelerometer_alone_recovers_the_modulus_and_the_hub() -> None:
    # One seed, the tolerances of the gauge's test (docs/identification.md: 20 draws).
    sheet = _sheet(ACCELEROMETER)
    truth = _truth(sheet)
    data = run_experiment(truth, ExperimentSpec(seed=2, delay=0.002))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        fit = identify(data, sheet)
    assert abs(fit.value("beam.youngs_modulus") / truth.beam.youngs_modulus - 1) < 0.005
    assert abs(fit.value("hub.inertia") / truth.hub.inertia - 1) < 0.02
    assert fit.residual_rms["a_tip"] < 1.1e-2


def test_the_grey_box_model_reads_the_arrays_as_the_fem_does(paper_rig) -> None:
    # Reference: the FEM truth, noise-free, exact parameters, on the paper's rig with both
    # films and a root gauge, a hub-carried tip sensor and a second film at mid-span (the
    # actuator's step bends only the film's span: the gauge outside it reads the modes'
    # slowly converging curvature unless the static correction completes it). Measured:
    # RMS errors of 0.05 %, 0.06 % and 0.07 % of each signal's RMS with the correction;
    # without it the gauge is 82 % off and the film 6.8 %.
    import dataclasses

    from fem_plant.rig import FilmSensorSpec, TipPositionSpec

    film = dataclasses.replace(paper_rig.sensor, start=0.40)
    sensors = [GAUGE, TipPositionSpec(name="w_tip", absolute=False, sensitivity=100.0),
               FilmSensorSpec(name="v_oc2", film=film)]  # fmt: skip
    rig = _truth(paper_rig.replace(sensors=sensors))
    data = run_experiment(rig, ExperimentSpec(noise={}, quantize=False))
    names = [x.name for x in sensors]
    u = data.array(["v_m", "v_p"])

    def errors(static_correction: bool) -> np.ndarray:
        from studies.identification import GreyBoxModel

        model = GreyBoxModel(rig, data.Ts, names, static_correction=static_correction)
        e = model.simulate(u) - data.array(names)
        return np.sqrt(np.mean(e**2, axis=0) / np.mean(data.array(names) ** 2, axis=0))

    assert np.all(errors(True) < 2e-3), errors(True)
    bare = errors(False)
    assert bare[0] > 0.3 and bare[2] > 0.03, bare
def test_the_paper_rig_with_a_root_gauge_beside_its_films(paper_rig) -> None:
    # The films' rig (both default tests) with a root gauge and an encoder added: the
    # gauge's rows with the static correction under the actuator's step (the case the
    # correction exists for, test above). One seed, issue 23's targets on the estimates
    # (docs/identification.md, 20 draws: J_h worst 0.93 %); the intervals are not checked
    # here (they hold the truth in 15-19 of 20 draws on this rig).
    sheet = paper_rig.replace(
        amplifier=TYPICAL_AMPLIFIER_DYNAMICS, sensor={"input_resistance": 1e6},
        sensors=[GAUGE, ENCODER],
    )  # fmt: skip
    truth = _truth(sheet)
    data = run_experiment(truth, ExperimentSpec(seed=1, delay=0.002))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        fit = identify(data, sheet)
    w_true, z_true = fem_free_modes(truth)
    w, z = fem_free_modes(fit.rig)
    assert np.all(np.abs(w[:2] / w_true[:2] - 1) < 0.005)
    assert abs(z[0] / z_true[0] - 1) < 0.10
    for name in ("hub.inertia", "hub.friction"):
        assert abs(fit.value(name) / rig_value(truth, name) - 1) < 0.02, name
    assert fit.residual_rms["strain_root"] < 1.1 * 5e-4  # the gauge's noise, not its signal


def test_a_film_of_the_sensor_array_gets_its_d31_fitted(paper_rig) -> None:
    """Issue 23's "each film's coefficient" for the films of the sensor array: a second
    sensor film at mid-span whose true d31 is 10 % above the data sheet's. Reference: the
    truth's d31. One seed; tolerance 2 %, the paper sensor film's d31 accuracy on these
    tests (docs/identification.md, 20 draws), and its 95 % interval holds the truth."""
    import dataclasses

    from fem_plant.rig import FilmSensorSpec

    film = dataclasses.replace(paper_rig.sensor, start=0.40, input_resistance=math.inf)
    sheet = paper_rig.replace(
        amplifier=TYPICAL_AMPLIFIER_DYNAMICS, sensor={"input_resistance": 1e6},
        sensors=[FilmSensorSpec(name="v_oc2", film=film)],
    )  # fmt: skip
    truth_film = dataclasses.replace(film, d31=1.1 * film.d31)
    truth = _truth(sheet).replace(sensors=[FilmSensorSpec(name="v_oc2", film=truth_film)])
    data = run_experiment(truth, ExperimentSpec(seed=1, delay=0.002))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        fit = identify(data, sheet)
    name = "sensors.v_oc2.d31"
    assert name in [p.name for p in fit.parameters]
    value = fit.value(name)
    assert value == pytest.approx(truth_film.d31, rel=0.02), value / truth_film.d31
    i = [p.name for p in fit.parameters].index(name)
    assert fit.lower[i] <= truth_film.d31 <= fit.upper[i]
    # the identified rig file carries it
    assert rig_value(fit.rig, name) == pytest.approx(value, rel=1e-12)
    with pytest.raises(InputError, match=r"sensors\.v_oc9\.d31.*no film 'v_oc9'"):
        identify(data, sheet, parameters=["sensors.v_oc9.d31"])


QUANSER_GAUGE = """base = "{base}"
{truth}
[[sensors]]
type = "encoder"
name = "theta_counts"
counts_per_rev = 4096

[[sensors]]
type = "strain_gauge"
name = "strain_root"
position = 0.0
gauge_length = 0.006
bridge_gain = 250.0
"""


def test_cli_round_trip_on_a_quanser_rig_with_a_root_gauge(tmp_path) -> None:
    # The shipped SRV02 + FLEXGAGE rig (a voltage-driven motor, no films, the encoder)
    # with a root strain gauge of the docs/rigs.md example's bridge; the truth's modulus
    # is 27.5 % below the data sheet's 200 GPa (issue 23: the published frequency is
    # 16.5 % below beam theory's) and its damping ratio is doubled.
    from pathlib import Path

    import studies

    base = Path(studies.__file__).parent / "rigs" / "quanser_flexgage.toml"
    sheet = tmp_path / "sheet.toml"
    sheet.write_text(QUANSER_GAUGE.format(base=base.as_posix(), truth=""))
    truth = tmp_path / "truth.toml"
    truth.write_text(QUANSER_GAUGE.format(
        base=base.as_posix(), truth="damping_ratio = 0.02\n[beam]\nyoungs_modulus = 1.45e11\n"
    ))  # fmt: skip
    data = tmp_path / "data.csv"
    assert main(["experiment", "--config", str(truth), "--out", str(data)]) == 0
    text = data.read_text()
    assert "# units: time=s, v_m=V, v_theta=V, theta_counts=counts, strain_root=V" in text
    out = tmp_path / "identified.toml"
    assert main(["identify", str(data), "--rig", str(sheet), "--out", str(out), "--quiet"]) == 0
    rig = RigSpec.from_toml(out)
    assert [s.name for s in rig.sensors] == ["theta_counts", "strain_root"]
    assert rig.sensors[1] == RigSpec.from_toml(sheet).sensors[1]  # its gain: the rig file's
    assert abs(rig.beam.youngs_modulus / 1.45e11 - 1) < 0.005
    assert abs(rig.damping_ratio / 0.02 - 1) < 0.05
    report = (tmp_path / "identified.md").read_text()
    assert "offset of strain_root" in report
    # The SRV02 has no analog angle signal (its encoder_gain is a placeholder): a record
    # without v_theta is read, and the hub angle fitted by the counts alone.
    record = read_measurement(data, ("v_m",), ())
    lacking = record.__class__(
        record.time, {n: v for n, v in record.signals.items() if n != "v_theta"},
        {n: u for n, u in record.units.items() if n != "v_theta"}, record.notes,
    )  # fmt: skip
    counts_only = write_measurement(tmp_path / "counts_only.csv", lacking)
    out2 = tmp_path / "counts_only.toml"
    assert main(["identify", str(counts_only), "--rig", str(sheet), "--out", str(out2),
                 "--quiet"]) == 0  # fmt: skip
    assert abs(RigSpec.from_toml(out2).beam.youngs_modulus / 1.45e11 - 1) < 0.005
    assert "| v_theta |" not in (tmp_path / "counts_only.md").read_text()


def test_a_file_without_a_sensor_column_names_it(tmp_path, capsys) -> None:
    sheet = _sheet(GAUGE)
    data = run_experiment(sheet, ExperimentSpec(seed=0, duration=1.0))
    rig_file = tmp_path / "rig.toml"
    rig_file.write_text(sheet.to_toml())
    lacking = data.__class__(
        data.time, {n: v for n, v in data.signals.items() if n != "strain_root"},
        {n: u for n, u in data.units.items() if n != "strain_root"}, data.notes,
    )  # fmt: skip
    path = write_measurement(tmp_path / "d.csv", lacking)
    inputs, outputs = rig_signals(sheet)
    with pytest.raises(InputError, match=r"missing column\(s\) \['strain_root'\]"):
        read_measurement(path, inputs, outputs, units=rig_units(sheet))
    out = tmp_path / "r.toml"
    assert main(["identify", str(path), "--rig", str(rig_file), "--out", str(out)]) == 2
    assert "missing column(s) ['strain_root']" in capsys.readouterr().err
    # v_theta may be absent beside an encoder in counts, not on a rig without one
    no_angle = write_measurement(tmp_path / "n.csv", data.__class__(
        data.time, {n: v for n, v in data.signals.items() if n != "v_theta"},
        {n: u for n, u in data.units.items() if n != "v_theta"}, data.notes,
    ))  # fmt: skip
    plain = tmp_path / "plain.toml"
    plain.write_text(sheet.replace(sensors=[GAUGE]).to_toml())
    assert main(["identify", str(no_angle), "--rig", str(plain), "--out", str(out)]) == 2
    assert "missing column(s) ['v_theta']" in capsys.readouterr().err
    # the encoder's column in V instead of counts: named with the unit expected
    wrong = write_measurement(tmp_path / "w.csv", data.__class__(
        data.time, data.signals, {**data.units, "theta_counts": "V"}, data.notes
    ))  # fmt: skip
    assert main(["identify", str(wrong), "--rig", str(rig_file), "--out", str(out)]) == 2
    assert "'theta_counts' is in 'V'; expected 'counts'" in capsys.readouterr().err
