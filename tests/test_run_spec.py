"""The typed run description (studies.run): checked once, exact dict round trip, one id.

References: the case ids published with the six shipped studies (docs/studies/*/cases.csv,
computed by the configuration code this description replaced): every one must be what the
study files give now; the default configuration's id before the loop table existed
(c6965666974b); the dict form, which must read back to an equal run, and whose re-read dict
must be the same dict.
"""

from __future__ import annotations

import math
import pickle
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from fem_plant.errors import InputError, InputTypeError
from fem_plant.rig import RigSpec
from studies.build import build_plant, build_run, simulate_run
from studies.mismatch.spec import load_study
from studies.predictor import PARAMETER_ERRORS, predictor_rig
from studies.registry import CONTROLLERS, PLANTS
from studies.run import RunSpec, is_key, key_label
from studies.run_id import PUBLISHED

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ("ei_jh_grid", "imperfections", "manoeuvre_speed", "modes_coupling", "monte_carlo",
           "static_correction")  # fmt: skip

RUNS = [
    {},
    {"plant": "reduced", "process_modes": 3},
    {"controller": {"kind": "pi", "Ts": 0.02}, "manoeuvre": {"duration": 2.0}},
    {"controller": {"kind": "lqr", "tuning": "robust"}},
    {"controller": {"p": 50, "m": 3, "output_weights": 2, "move_weights": [0.5, 0.25]}},
    {"truth": {"sensor": "none", "hub": {"coulomb_friction": 0.1}}, "loop": {"delay": 0.004}},
    {"predictor": {"errors": {"hub_inertia": 0.5}, "film_mechanics": True}, "fem_elements": 20},
    {"manoeuvre": {"move_time": 2.0, "noise_std": [1e-4, 1e-5], "seed": 3}},
]


@pytest.mark.parametrize("name", SHIPPED)
def test_every_published_case_id_is_unchanged(name) -> None:
    """The shipped studies' case ids (docs/studies/<name>/cases.csv) from their study files:
    every case, no other."""
    spec = load_study(ROOT / "studies" / "configs" / f"{name}.toml")
    ids = [case.case_id for case in spec.iter_cases()]
    published = pd.read_csv(ROOT / "docs" / "studies" / name / "cases.csv")["case_id"]
    assert len(ids) == len(set(ids)) == spec.n_cases == len(published)
    assert set(ids) == set(published)


def test_the_default_run_keeps_its_first_id() -> None:
    assert RunSpec().run_id() == "c6965666974b"
    # Later keys at their defaults, written out, are the same run: the same id.
    explicit = RunSpec.from_dict(
        {"loop": {"delay": 0, "v_oc_bits": 0}, "predictor": {"film_mechanics": False},
         "controller": {"tuning": None}}
    )  # fmt: skip
    assert explicit == RunSpec() and explicit.run_id() == "c6965666974b"
    # Away from their defaults, they count.
    changed = {
        RunSpec.from_dict({"loop": {"delay": 0.005}}).run_id(),
        RunSpec.from_dict({"predictor": {"film_mechanics": True}}).run_id(),
        RunSpec.from_dict({"controller": {"tuning": "robust"}}).run_id(),
        RunSpec.from_dict({"controller": {"kind": "lqr"}}).run_id(),
    }
    assert len(changed) == 4 and "c6965666974b" not in changed


@pytest.mark.parametrize("data", RUNS)
def test_the_dict_form_round_trips_exactly(data) -> None:
    run = RunSpec.from_dict(data)
    again = RunSpec.from_dict(run.to_dict())
    assert again == run and again.to_dict() == run.to_dict()
    assert again.run_id() == run.run_id() and hash(again) == hash(run)
    assert pickle.loads(pickle.dumps(run)) == run  # what a worker process receives
    # The dict form has every key of the run's kinds, plain values only.
    text = repr(run.to_dict())
    assert "(" not in text.replace("inf", "")  # no tuples, no objects


def test_a_kind_keeps_only_its_own_settings() -> None:
    """A PI run has no horizon, a reduced process no mesh; changing the kind drops the other
    kind's keys (they are accepted in a shared table, and still checked)."""
    mpc = RunSpec.from_dict({"controller": {"p": 50}})
    pi = mpc.with_changes({"controller.kind": "pi"})
    assert pi.to_dict()["controller"] == {"kind": "pi", "Ts": 0.01}
    assert RunSpec.from_dict({"controller": {"kind": "pi", "p": 50}}) == pi
    with pytest.raises(InputError, match=r"^controller\.p: must be an integer >= 1, got 0"):
        RunSpec.from_dict({"controller": {"kind": "pi", "p": 0}})
    reduced = RunSpec.from_dict({"plant": "reduced", "fem_elements": 20})
    assert "fem_elements" not in reduced.to_dict()
    with pytest.raises(InputError, match=r"^fem_elements: must be an integer >= 1, got -3"):
        RunSpec.from_dict({"plant": "reduced", "fem_elements": -3})


def test_with_changes_is_from_dict_of_the_changed_dict() -> None:
    base = RunSpec.from_dict({"plant": "reduced"})
    changes = {
        "predictor.errors.bending_stiffness": -0.2,
        "truth.hub.coulomb_friction": 0.06,
        "loop.v_theta_bits": 12,
        "controller.kind": "pi",
        "manoeuvre.seed": 4,
    }
    data = base.to_dict()
    data["predictor"]["errors"]["bending_stiffness"] = -0.2
    data["truth"]["hub"]["coulomb_friction"] = 0.06
    data["loop"]["v_theta_bits"] = 12
    data["controller"] = {"kind": "pi", "Ts": 0.01}
    data["manoeuvre"]["seed"] = 4
    changed = base.with_changes(changes)
    assert changed == RunSpec.from_dict(data) and changed.to_dict() == data
    assert base.to_dict()["loop"]["v_theta_bits"] == 0  # the base is untouched
    with pytest.raises(InputError, match=r"^truth\.hub\.colour: not a configuration key"):
        base.with_changes({"truth.hub.colour": 1})


@pytest.mark.parametrize(
    ("data", "error", "match"),
    [
        ({"truth": 5}, InputTypeError, r"^truth: must be a table, got 5"),
        ({"truth": {"beam": {"length": -1.0}}}, InputError, r"^truth\.beam\.length: must be"),
        ({"plant": "truth"}, InputError, r"^plant: must be one of \['fem', 'reduced'\]"),
        ({"controller": {"kind": "lqg"}}, InputError, r"^controller\.kind: must be one of"),
        (
            {"controller": {"p": 70, "m": 80}},
            InputError,
            r"^controller\.m: must not exceed controller\.p",
        ),
        ({"controller": {"Ts": 0}}, InputError, r"^controller\.Ts: must be a positive time"),
        ({"controller": {"p": 2.5}}, InputTypeError, r"^controller\.p: must be an integer"),
        ({"predictor": {"n_modes": "two"}}, InputTypeError, r"^predictor\.n_modes: must be an"),
        ({"predictor": {"errors": {"EI": 0.1}}}, InputError, r"^predictor\.errors\.EI: unknown"),
        ({"predictor": {"errors": {"hub_inertia": -1}}}, InputError, r"> -1, got -1"),
        ({"manoeuvre": {"duration": 1.005}}, InputError, r"^manoeuvre\.duration: must be a whole"),
        ({"manoeuvre": {"noise_std": [1e-3]}}, InputError, r"^manoeuvre\.noise_std: must be 2"),
        ({"loop": {"delay": 0.02}}, InputError, r"^loop\.delay: must be in \[0, controller\.Ts"),
        ({"loop": {"jitter": 1}}, InputError, r"^loop\.jitter: unknown key"),
        ({"fem_elements": 3}, InputError, r"^fem_elements: must be at least"),
        ({"colour": "red"}, InputError, r"^colour: unknown key"),
        (
            {"truth": {"sensor": "none"}, "predictor": {"errors": {"sensor_coefficient": 0.1}}},
            InputError,
            r"^predictor\.errors\.sensor_coefficient: the rig has no sensor",
        ),
    ],
)
def test_every_error_names_the_dotted_key(data, error, match) -> None:
    with pytest.raises(error, match=match):
        RunSpec.from_dict(data)


def test_the_predictor_rig_is_the_truth_with_the_designers_errors() -> None:
    """value_predictor = value_truth (1 + error), through the one predictor-rig function."""
    run = RunSpec.from_dict(
        {"predictor": {"errors": {"bending_stiffness": 0.2, "hub_inertia": -0.1},
                       "tip_mass": 0.05}}
    )  # fmt: skip
    rig, truth = run.predictor_rig, run.truth
    assert rig.beam.youngs_modulus == truth.beam.youngs_modulus * 1.2
    assert rig.hub.inertia == truth.hub.inertia * 0.9 and rig.tip_mass == 0.05
    assert rig.beam.density == truth.beam.density  # EI through E: the mass unchanged
    assert predictor_rig(truth, {"hub_inertia": -0.1, "bending_stiffness": 0.2},
                         tip_mass=0.05, film_mechanics=False) == rig  # fmt: skip
    assert set(PARAMETER_ERRORS) == set(run.predictor.errors)


def test_a_rig_without_films_runs_through_the_builder() -> None:
    """A bare beam (no sensor, no actuator) from a study's dict: built and run on the
    reduced process, v_oc reading 0 V and v_p without effect (the bare-rig rule)."""
    run = RunSpec.from_dict(
        {"plant": "reduced", "truth": {"sensor": "none", "actuator": "none"},
         "controller": {"kind": "pi"}, "manoeuvre": {"duration": 2.0}}
    )  # fmt: skip
    assert run.to_dict()["truth"]["sensor"] is None
    traj = simulate_run(build_run(run))
    assert traj.completed and np.all(traj.signals["v_oc"] == 0.0)
    assert run.run_id() != run.with_changes({"truth.tip_mass": 0.01}).run_id()


def test_labels_and_keys_come_from_the_fields_that_define_them() -> None:
    assert key_label("predictor.errors.hub_inertia") == ("J_h error", "%")
    assert key_label("truth.sensor.input_resistance") == ("sensor input resistance (I7)", "ohm")
    assert key_label("truth.actuator.length") == ("actuator length", "m")
    assert key_label("controller.p") == ("prediction horizon p", "samples")
    assert key_label("fem_elements") == ("FEM elements", "")
    assert key_label("loop.delay") == ("computational delay (I1)", "s")
    for key in ("plant", "fem_elements", "process_modes", "controller.kind", "controller.p",
                "truth.sensor.d31", "truth.gravity", "predictor.errors.beam_density"):
        assert is_key(key), key
    for key in ("truth", "truth.beam", "predictor.errors", "controller", "truth.beam.colour",
                "predictor.errors.EI", "colour"):
        assert not is_key(key), key


def test_the_registries_hold_the_built_in_kinds() -> None:
    assert sorted(CONTROLLERS.names()) == ["lqr", "mpc", "pd", "pi"]
    assert sorted(PLANTS.names()) == ["fem", "reduced"]
    assert CONTROLLERS["mpc"].predictions and not CONTROLLERS["pi"].predictions
    # Each kind's dict form holds the published keys of its table at their defaults, but
    # the MPC's p, which the design derives since issue 21 (None; hashed at the published
    # 70, studies.run_id).
    mpc = RunSpec().to_dict()["controller"]
    assert mpc["p"] is None
    published = {k: mpc[k] for k in PUBLISHED["controller"] if k != "p"}
    assert published == {k: v for k, v in PUBLISHED["controller"].items() if k != "p"}
    assert PUBLISHED["controller"]["p"] == 70


def test_the_builder_builds_the_kind_the_run_names() -> None:
    from mpc import LinearMPC, PIController
    from reduced_model import LinearPlant
    from studies.kinds.lqr import LQRController

    for kind, cls in (("mpc", LinearMPC), ("pi", PIController), ("lqr", LQRController)):
        run = RunSpec.from_dict({"plant": "reduced", "controller": {"kind": kind}})
        assert isinstance(build_run(run).controller, cls)
    assert isinstance(build_plant(RunSpec.from_dict({"plant": "reduced"})), LinearPlant)
    with pytest.raises(InputTypeError, match=r"^run: expected a RunSpec"):
        build_run({"plant": "reduced"})  # type: ignore[arg-type]


def test_the_memory_check_names_the_duration() -> None:
    run = RunSpec.from_dict({"manoeuvre": {"duration": 1e9}})
    with pytest.raises(InputError, match=r"^manoeuvre\.duration: a run of 1e\+09 s"):
        build_run(run)
    assert math.isfinite(run.manoeuvre.duration)


def test_the_truth_rig_is_the_paper_rig_with_the_changes() -> None:
    run = RunSpec.from_dict({"truth": {"tip_mass": 0.02, "hub": {"inertia": 0.2}}})
    assert run.truth == RigSpec.paper().replace(tip_mass=0.02, hub={"inertia": 0.2})


def test_the_memory_check_names_the_controller_whose_build_cannot_fit() -> None:
    """Issue 22 item 6: a study with controller.p = 1e6, m = 1e4 died in every case with
    numpy's MemoryError; now the run is refused before any work, naming the controller."""
    run = RunSpec.from_dict({"controller": {"p": 1_000_000, "m": 10_000}})
    with pytest.raises(
        InputError,
        match=r"^controller: building the MPC \(p = 1000000, m = 10000\) needs about "
        r"3\d\.\d TB of memory",
    ):
        build_run(run)


@pytest.mark.parametrize("key", ["predictor.n_modes", "process_modes"])
def test_the_number_of_modes_is_bounded_with_its_reason(key) -> None:
    """Issue 22 item 7: predictor.n_modes = 1000 was silent for more than 150 s (the MPC's
    build grows as the cube of the states). The bound is reduced_model.MAX_MODES; at it the
    run is still described (the bound is not off by one)."""
    from reduced_model import MAX_MODES, AssumedModesModel

    part, _, leaf = key.rpartition(".")
    data = {"plant": "reduced", **({part: {leaf: 1000}} if part else {leaf: 1000})}
    with pytest.raises(InputError, match=rf"^{key}: must be at most {MAX_MODES} modes, got 1000 "
                       r"\(past it Euler-Bernoulli theory"):
        RunSpec.from_dict(data)
    assert RunSpec.from_dict({"predictor": {"n_modes": MAX_MODES}}).predictor.n_modes == 100
    # The model class takes any number (the modal series' convergence, tests/test_statics.py).
    assert AssumedModesModel(RigSpec.paper(), 400).n_modes == 400
