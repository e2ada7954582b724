"""Grey-box identification (studies.identification): the model against the project's
simulators, the fit on the FEM truth with noise (fixed seeds), identifiability, the CLI."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from fem_plant.errors import InputError
from fem_plant.rig import TYPICAL_AMPLIFIER_DYNAMICS, RigSpec
from reduced_model import AssumedModesModel, LinearPlant
from studies.cli import main
from studies.experiment import ExperimentSpec, experiment_commands, run_experiment
from studies.harness import OpenLoop, simulate
from studies.identification import (
    GreyBoxModel,
    IdentificationError,
    fem_free_modes,
    identify,
    rig_value,
)
from studies.loop import LoopOptions
from studies.measurement import Measurement, read_measurement

TS = 0.01


def _sheet() -> RigSpec:
    lag_only = {
        **TYPICAL_AMPLIFIER_DYNAMICS, "motor_slew_rate": np.inf, "piezo_slew_rate": np.inf
    }
    return RigSpec.paper().replace(amplifier=lag_only, sensor={"input_resistance": 1e6})


def _truth(sheet: RigSpec) -> RigSpec:
    """Off the data sheet as issue 23's study: modulus -20 %, damping 3x, hub inertia +40 %."""
    return sheet.replace(
        beam={"youngs_modulus": 0.8 * 6.9e10}, damping_ratio=0.03, hub={"inertia": 0.196}
    )


def test_grey_box_model_equals_the_discretized_model(paper_rig) -> None:
    # Reference: AssumedModesModel.discretize (the exact ZOH with the feedthrough's u_prev
    # states, C3), simulated step by step; the grey-box model without imperfections is the
    # same linear map: equal to round-off.
    model = AssumedModesModel(paper_rig, 4, damping="stiffness", static_correction=True)
    disc = model.discretize(TS)
    u, _ = experiment_commands(paper_rig, ExperimentSpec(duration=1.0))
    x = np.zeros(disc.A.shape[0])
    y_ref = np.empty((u.shape[0], 2))
    for k in range(u.shape[0]):
        y_ref[k] = disc.C @ x
        x = disc.A @ x + disc.B @ u[k]
    grey = GreyBoxModel(paper_rig, TS, ("v_theta", "v_oc"), lagged_feedthrough=False)
    y = grey.simulate(u)
    scale = np.abs(y_ref).max()
    assert np.max(np.abs(y - y_ref), axis=0) == pytest.approx([0, 0], abs=1e-12 * scale)


def test_grey_box_model_equals_the_loop_with_its_imperfections() -> None:
    # Reference: the project's loop (studies.harness.simulate on LinearPlant: the amplifier
    # lag stepped exactly, the sensor high-pass exact for v_oc linear over each of 20
    # substeps, the delay by splitting the plant step) against the grey-box model's
    # augmented, delayed discretization. The tolerance is the high-pass's h^2 bound of
    # docs/studies.md at h = Ts / 20 (its error on this 30 mV signal: about 1e-9 V).
    sheet = _sheet()
    rig = sheet.replace(sensor={"input_resistance": 1e5})  # tau = 0.27 s: a visible high-pass
    spec = ExperimentSpec(duration=1.0)
    u, _ = experiment_commands(rig, spec)
    plant = LinearPlant(AssumedModesModel(rig, 4, damping="stiffness"))
    run = simulate(
        plant,
        OpenLoop(lambda t: u[min(round(t / TS), len(u) - 1)], TS),
        np.zeros(2),
        len(u) * TS,
        TS,
        substeps=20,
        loop=LoopOptions(delay=0.003),
    )
    grey = GreyBoxModel(rig, TS, ("v_theta", "v_oc"), delay=0.003, static_correction=False)
    y = grey.simulate(u)
    err = np.max(np.abs(y - run.measurement), axis=0)
    assert err[0] < 1e-10 and err[1] < 2e-8, err
    # the delay is in: without it the error is far larger
    undelayed = GreyBoxModel(rig, TS, ("v_theta", "v_oc"), static_correction=False)
    assert np.max(np.abs(undelayed.simulate(u) - run.measurement)[:, 1]) > 100 * err[1]


def test_grey_box_slew_equals_the_exactly_stepped_amplifier(paper_rig) -> None:
    # Reference: LinearPlant steps the amplifier's closed form exactly (the step split
    # where the slew phase ends, docs/modeling.md I3). The grey-box model's slew is a jump
    # of the lag state with the slew phase's input area, exact to first order in the
    # 0.4 ms slew time of a 200 V piezo step: 2e-8 V RMS on v_oc, against 4.4e-6 V
    # without it (the lag alone).
    rig = paper_rig.replace(amplifier=TYPICAL_AMPLIFIER_DYNAMICS)
    u, _ = experiment_commands(rig, ExperimentSpec(tests=("actuator",), duration=2.0))
    plant = LinearPlant(AssumedModesModel(rig, 4, damping="stiffness"))
    run = simulate(
        plant,
        OpenLoop(lambda t: u[min(round(t / TS), len(u) - 1)], TS),
        np.zeros(2),
        len(u) * TS,
        TS,
        substeps=10,
    )
    grey = GreyBoxModel(rig, TS, ("v_theta", "v_oc"), static_correction=False)
    rms = np.sqrt(np.mean((grey.simulate(u) - run.measurement) ** 2, axis=0))
    assert rms[0] < 1e-8 and rms[1] < 5e-8, rms
    grey._slew = []  # the lag alone
    lag_only = np.sqrt(np.mean((grey.simulate(u) - run.measurement) ** 2, axis=0))
    assert lag_only[1] > 50 * rms[1]


@pytest.fixture(scope="module")
def fits() -> list[tuple[RigSpec, object]]:
    sheet = RigSpec.paper().replace(
        amplifier=TYPICAL_AMPLIFIER_DYNAMICS, sensor={"input_resistance": 1e6}
    )
    truth = _truth(sheet)
    out = []
    for seed in (0, 1):
        data = run_experiment(truth, ExperimentSpec(seed=seed, delay=0.002))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            out.append((truth, identify(data, sheet)))
    return out


def test_identification_meets_the_targets_on_fixed_seeds(fits) -> None:
    # Issue 23's targets on the FEM truth with imperfections (amplifier lag and slew, the
    # sensor's 1 Mohm input, a 2 ms delay, 16-bit ADCs, the default noise), two seeds: the
    # FEM's free-hub modes of the identified rig against the truth's (both linearized),
    # 0.5 % on the first two frequencies, 10 % on the first damping ratio, 2 % on the hub's
    # inertia and friction; every 95 % interval holds the truth on these seeds.
    truth = fits[0][0]
    w_true, z_true = fem_free_modes(truth)
    for _, fit in fits:
        w, z = fem_free_modes(fit.rig)
        assert np.all(np.abs(w[:2] / w_true[:2] - 1) < 0.005), w[:2] / w_true[:2] - 1
        assert abs(z[0] / z_true[0] - 1) < 0.10
        for name in ("hub.inertia", "hub.friction"):
            assert abs(fit.value(name) / rig_value(truth, name) - 1) < 0.02, name
        for i, p in enumerate(fit.parameters):
            value = 0.0 if p.name.startswith("offset.") else rig_value(truth, p.name)
            assert fit.lower[i] <= value <= fit.upper[i], (p.name, fit.lower[i], fit.upper[i])
        # the residual is the noise (1 mV, 20 uV with the ADC's 31 uV step): whitened ~ 1
        assert fit.settings["residual_variance"] == pytest.approx(1.0, abs=0.1)


def test_an_input_that_excites_nothing_is_named(paper_rig) -> None:
    truth = _truth(paper_rig)
    data = run_experiment(truth, ExperimentSpec(tests=("motor",), seed=3))
    with pytest.raises(IdentificationError, match=r"do not determine \['actuator.d31"):
        identify(data, paper_rig)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        fit = identify(data, paper_rig, fixed=("actuator.d31",))
    assert "actuator.d31" not in [p.name for p in fit.parameters]
    # without the actuator's test the second mode is barely excited, and the modulus and
    # the hub's inertia trade off along the first frequency: 3.3 % on this seed
    assert abs(fit.value("hub.inertia") / 0.196 - 1) < 0.05


def test_a_model_error_is_reported(paper_rig) -> None:
    # Data from the grey-box model itself with white noise (the estimator's own model) and,
    # in the second record, a 30 rad/s vibration of 1 mV that no parameter explains: the
    # first fit is quiet, the second names v_oc and the factor over the noise floor.
    u, described = experiment_commands(paper_rig, ExperimentSpec())
    y0 = GreyBoxModel(paper_rig, TS, ("v_theta", "v_oc")).simulate(u)
    rng = np.random.default_rng(5)
    y = y0 + rng.standard_normal(y0.shape) * [1e-3, 2e-5]
    t = np.arange(len(u)) * TS

    def record(v_oc: np.ndarray) -> Measurement:
        signals = {"v_m": u[:, 0], "v_p": u[:, 1], "v_theta": y[:, 0], "v_oc": v_oc}
        return Measurement(t, signals, notes={"tests": ", ".join(described)})

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no warning but correlations
        warnings.filterwarnings("ignore", message=".*correlated")
        clean = identify(record(y[:, 1]), paper_rig)
    assert not [w for w in clean.warnings if "unexplained" in w]
    with pytest.warns(UserWarning, match=r"v_oc: the fit leaves .* unexplained, \d+ times"):
        identify(record(y[:, 1] + 1e-3 * np.sin(30.0 * t)), paper_rig)


def test_bad_requests_are_named_before_any_fit(paper_rig) -> None:
    names = ("v_m", "v_p", "v_theta", "v_oc")
    data = Measurement(np.arange(50) * TS, {n: np.arange(50.0) for n in names})
    with pytest.raises(InputError, match=r"parameters: unknown 'beam\.colour'"):
        identify(data, paper_rig, parameters=["beam.colour"])
    with pytest.raises(InputError, match=r"fixed: 'hub\.radius' is not among"):
        identify(data, paper_rig, fixed=["hub.radius"])
    with pytest.raises(InputError, match=r"delay: must be in \[0, Ts"):
        identify(data, paper_rig, delay=0.02)
    with pytest.raises(InputError, match="the rig has no actuator"):
        identify(data, paper_rig.replace(actuator=None), parameters=["actuator.d31"])
    with pytest.raises(InputError, match="missing signal"):
        identify(Measurement(data.time, {"v_m": data.time}), paper_rig)


def test_a_rig_with_a_motor_is_fitted_as_its_first_order_hub_and_array_actuators_refused(
    paper_rig,
) -> None:
    """A data sheet with a [motor] was a TypeError (hub.torque_constant is None there); it
    is identified as its first-order equivalent (M1), the values the designs read. A rig
    with array actuators is refused by name (the grey-box model drives v_m and v_p only;
    sensor arrays are fitted: tests/test_identification_arrays.py)."""
    from fem_plant.rig import QUANSER_SRV02_HIGH_GEAR, FilmActuatorSpec

    srv02 = paper_rig.replace(motor=QUANSER_SRV02_HIGH_GEAR)
    folded = srv02.first_order()
    truth = folded.replace(hub={"inertia": 1.2 * folded.hub.inertia})
    data = run_experiment(truth, ExperimentSpec(seed=2))
    result = identify(data, srv02, parameters=["hub.inertia", "hub.torque_constant"])
    assert result.rig.motor is None
    assert abs(result.rig.hub.inertia / truth.hub.inertia - 1) < 0.01
    second = FilmActuatorSpec(
        name="v_p2", film=paper_rig.actuator, voltage_min=-200.0, voltage_max=200.0
    )
    with pytest.raises(InputError, match=r"^rig\.actuators: identify drives the paper's "
                       r"inputs .*\['v_p2'\]"):
        identify(data, paper_rig.replace(actuators=[second]))


def test_cli_experiment_then_identify(tmp_path) -> None:
    truth = tmp_path / "truth.toml"
    truth.write_text('base = "paper"\ndamping_ratio = 0.03\n[beam]\nyoungs_modulus = 5.52e10\n')
    data = tmp_path / "data.csv"
    assert main(["experiment", "--config", str(truth), "--out", str(data), "--seed", "4"]) == 0
    record = read_measurement(data)
    assert record.time.size == 1000 and record.notes["seed"] == "4"
    assert [s[0] for s in record.segments()] == ["motor", "actuator"]
    out = tmp_path / "identified.toml"
    assert main(["identify", str(data), "--out", str(out), "--quiet"]) == 0
    rig = RigSpec.from_toml(out)
    assert abs(rig.beam.youngs_modulus / 5.52e10 - 1) < 0.01
    assert abs(rig.damping_ratio / 0.03 - 1) < 0.05
    report = (tmp_path / "identified.md").read_text()
    assert "| beam Young's modulus E" in report and "95 % interval" in report
    for name in ("identified_frf.png", "identified_fit.png"):
        assert (tmp_path / name).stat().st_size > 10_000


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (["experiment", "--tests", "motor,wiggle"], "tests: unknown test"),
        (["experiment", "--noise", "v_theta"], "--noise: must be OUTPUT=V"),
        (["experiment", "--duration", "0"], "--duration: must be a positive time"),
        (["experiment", "--delay", "0.5"], r"--delay: must be in \[0, Ts"),
    ],
)
def test_cli_experiment_errors(tmp_path, capsys, argv: list[str], match: str) -> None:
    assert main([*argv, "--out", str(tmp_path / "d.csv")]) == 2
    assert pytest.importorskip("re").search(match, capsys.readouterr().err)
    assert not (tmp_path / "d.csv").exists()


def test_cli_identify_names_a_wrong_file(tmp_path, capsys) -> None:
    path = tmp_path / "d.csv"
    units = "# units: time=s, v_m=V, v_p=V, v_theta=deg, v_oc=V\n"
    path.write_text(units + "time,v_m,v_p,v_theta,v_oc\n")
    assert main(["identify", str(path), "--out", str(tmp_path / "r.toml")]) == 2
    assert "'v_theta' is in 'deg'; expected 'V'" in capsys.readouterr().err
