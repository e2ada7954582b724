"""Mismatch studies: study files, the case function, the runner (resume, failures, Dask)."""

from __future__ import annotations

import json
import re
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

import studies.mismatch.case as case_module
from fem_plant.errors import InputError, InputTypeError
from studies.mismatch import (
    case_id,
    load_study,
    run_case,
    run_study,
    study_from_dict,
)
from studies.run import RunSpec

# Timing metrics measure this machine, not the case; everything else is deterministic.
TIMING = {"qp_time_median_us", "qp_time_p99_us", "qp_time_max_us"}


def _study(tmp_path: Path, text: str, name: str = "study.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


TINY = """
name = "tiny"
plant = "reduced"
[manoeuvre]
duration = 2.0
[grid]
"predictor.errors.bending_stiffness" = [-0.2, 0.2]
"predictor.n_modes" = [1, 2]
"""


def _comparable(result: dict) -> dict:
    return {
        "case_id": result["case_id"],
        "status": result["status"],
        "reason": result["reason"],
        "metrics": {k: v for k, v in (result["metrics"] or {}).items() if k not in TIMING},
    }


def _assert_same_results(a: list[dict], b: list[dict]) -> None:
    """Case for case: same identity and status, every non-timing metric bitwise equal.

    Exact since mpc loads ProxSuite's SSE2 build (docs/controller.md, determinism): the
    AVX builds rounded differently with the heap's alignment, 1e-14 V in first moves.
    """
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        cx, cy = _comparable(x), _comparable(y)
        assert (cx["case_id"], cx["status"], cx["reason"]) == (
            cy["case_id"],
            cy["status"],
            cy["reason"],
        )
        assert cx["metrics"].keys() == cy["metrics"].keys()
        for key, value in cx["metrics"].items():
            other = cy["metrics"][key]
            assert value == other or (value != value and other != other), key  # NaN == NaN


def test_study_expands_grid_with_nominal_first(tmp_path) -> None:
    spec = load_study(_study(tmp_path, TINY))
    cases = spec.cases()
    assert [c.label for c in cases][:2] == [
        "nominal",
        "predictor.errors.bending_stiffness=-0.2, predictor.n_modes=1",
    ]
    assert len(cases) == 5 == spec.n_cases  # nominal + 2 x 2
    assert len({c.case_id for c in cases}) == 5
    errors = cases[1].config["predictor"]["errors"]
    assert errors["bending_stiffness"] == -0.2
    assert all(v == 0.0 for k, v in errors.items() if k != "bending_stiffness")
    assert cases[0].config["plant"] == "reduced" and cases[0].config["manoeuvre"]["duration"] == 2.0
    # Defaults fill everything the file omits.
    assert cases[0].config["controller"] == RunSpec().to_dict()["controller"]


def _count_runs(monkeypatch) -> list[RunSpec]:
    """Record the runs simulated (cases run in this process): every simulation of a case,
    by the study engine's case function or by run_case, goes through case._simulate."""
    seen: list[RunSpec] = []
    real = case_module._simulate

    def counting(run, shape_interval):
        seen.append(run)
        return real(run, shape_interval)

    monkeypatch.setattr(case_module, "_simulate", counting)
    return seen


def test_nominal_in_the_grid_is_not_run_twice(tmp_path, monkeypatch) -> None:
    text = TINY.replace("[-0.2, 0.2]", "[0.0, 0.2]").replace("[1, 2]", "[1]")
    spec = load_study(_study(tmp_path, text))
    cases = spec.cases()
    # The grid point (0.0, 1) is the base configuration: the nominal case, listed once.
    assert [c.label for c in cases] == [
        "nominal",
        "predictor.errors.bending_stiffness=0.2, predictor.n_modes=1",
    ]
    assert spec.n_cases == 2
    seen = _count_runs(monkeypatch)
    results = run_study(spec, tmp_path / "out", workers=1, progress=False)
    assert len(seen) == 2 and len(results) == 2
    assert results.counts == {"ok": 2, "unstable": 0, "failed": 0}


@pytest.mark.parametrize(
    ("grid", "n_cases"),
    [
        # 0 and 0.0 are one value (issue 9, item 9): the nominal + one case.
        ({"truth.tip_mass": [0, 0.0, 0.01]}, 2),
        # A truth value equal to the paper rig's default is the nominal case.
        ({"truth.hub.torque_constant": [0.06, 0.1]}, 2),
        # fem_elements = 16 is the FEM's default mesh: the nominal (with the plant varied:
        # a mesh is a setting of the FEM plant kind, not of the reduced process).
        ({"plant": ["reduced", "fem"], "fem_elements": [16, 8]}, 3),
        # A parameter error of zero is no error; weights 1 and [1, 1] are one value.
        ({"predictor.errors.hub_inertia": [0, -0.0, 0.1]}, 2),
        ({"controller.output_weights": [1, [1, 1], [1.0, 1.0]]}, 2),
    ],
)
def test_case_identity_is_the_normalised_configuration(grid, n_cases) -> None:
    spec = study_from_dict({"name": "dup", "plant": "reduced", "grid": grid})
    cases = spec.cases()
    assert len(cases) == spec.n_cases == n_cases
    assert len({c.case_id for c in cases}) == n_cases


def test_a_setting_of_another_kind_is_refused_unless_the_kind_varies_too() -> None:
    """A reduced process has no mesh, a PI no horizon: varying them alone changes nothing,
    so the study is refused naming the key; with the kind varied too it is a real axis."""
    with pytest.raises(InputError, match=r"^grid\.fem_elements: not a setting of the base's "
                       r"plant 'reduced'"):  # fmt: skip
        study_from_dict({"name": "x", "plant": "reduced", "grid": {"fem_elements": [8, 16]}})
    with pytest.raises(InputError, match=r"^grid\.controller\.p: not a setting of the base's "
                       r"controller\.kind 'pi'"):  # fmt: skip
        study_from_dict(
            {"name": "x", "plant": "reduced", "controller": {"kind": "pi"},
             "grid": {"controller.p": [50, 70]}}
        )  # fmt: skip
    spec = study_from_dict(
        {"name": "x", "plant": "reduced", "controller": {"kind": "pi"},
         "grid": {"controller.kind": ["pi", "mpc"], "controller.p": [50, 70]}}
    )  # fmt: skip
    # pi (one case: p is not its setting), mpc at p = 50 and at p = 70.
    assert spec.n_cases <= 4 and len(spec.cases()) == 3


def test_a_base_setting_of_a_kind_the_base_does_not_run_is_refused() -> None:
    """``p`` in the [controller] table of a PI study, or ``fem_elements`` on a reduced one,
    would be dropped without a word, even with the kind varied (the other kinds start from
    the base's own settings: an MPC varied in from a PI base had p = 70, not the table's
    50). An error naming the key; the key goes where its kind is chosen."""
    for extra in ({}, {"grid": {"controller.kind": ["pi", "mpc"]}}):
        with pytest.raises(InputError, match=r"^controller\.p: not a setting of the base's "
                           r"controller\.kind 'pi'; give it where"):  # fmt: skip
            study_from_dict(
                {"name": "x", "plant": "reduced", "controller": {"kind": "pi", "p": 50}, **extra}
            )
    with pytest.raises(InputError, match=r"^fem_elements: not a setting of the base's plant "
                       r"'reduced'"):  # fmt: skip
        study_from_dict({"name": "x", "plant": "reduced", "fem_elements": 8,
                         "grid": {"plant": ["reduced", "fem"]}})  # fmt: skip
    # Where the kind is chosen: a named sweep level (or a grid key) carries its settings.
    named = study_from_dict(
        {"name": "x", "plant": "reduced", "controller": {"kind": "pi"},
         "sweep": {"mpc50": [{"controller.kind": "mpc", "controller.p": 50}]}}
    )  # fmt: skip
    assert [(c.run.controller.kind, c.run.get("controller.p") if c.run.controller.kind ==
             "mpc" else None) for c in named.cases()] == [("pi", None), ("mpc", 50)]  # fmt: skip
    # The base kind's own keys go with it to the kinds that share them (the LQR's tuning).
    shared = study_from_dict(
        {"name": "x", "plant": "reduced", "controller": {"tuning": "robust"},
         "grid": {"controller.kind": ["mpc", "lqr"]}}
    )  # fmt: skip
    assert {c.run.controller.kind: c.run.get("controller.tuning") for c in shared.cases()} == {
        "mpc": "robust", "lqr": "robust"}  # fmt: skip


def test_case_id_of_a_partial_configuration_is_that_of_its_normal_form() -> None:
    full = study_from_dict({"name": "x", "plant": "reduced"}).base
    assert case_id({"plant": "reduced"}) == case_id(full)
    assert case_id({"plant": "reduced", "truth": {"tip_mass": 0}}) == case_id(full)
    assert case_id({"plant": "reduced", "manoeuvre": {"duration": 4}}) == case_id(full)
    assert case_id({"plant": "reduced", "manoeuvre": {"duration": 3.0}}) != case_id(full)


def test_the_count_is_known_from_the_axes() -> None:
    grid = {"predictor.errors.bending_stiffness": [-0.1, 0.0, 0.1], "predictor.n_modes": [1, 2]}
    mc = {
        "n_cases": 4,
        "seed": 1,
        "distributions": {"predictor.errors.hub_inertia": {"kind": "normal", "std": 0.1}},
    }
    for data, n in (
        ({"grid": grid}, 6),  # 3 x 2, the nominal among them
        ({"grid": grid, "monte_carlo": mc}, 1 + 6 * 4),
        ({"monte_carlo": mc}, 1 + 4),
        ({}, 1),
    ):
        spec = study_from_dict({"name": "count", "plant": "reduced", **data})
        assert spec.n_cases == n == len(spec.cases())


@pytest.mark.parametrize(
    ("axes", "text"),
    [
        ({"grid": {"predictor.errors.hub_inertia": [-0.1, 0.0, 0.1],
                   "predictor.errors.bending_stiffness": [-0.1, 0.0, 0.1]}},
         "grid 3 x 3, the nominal a grid point"),
        ({"grid": {"predictor.errors.hub_inertia": [-0.1, 0.1],
                   "predictor.errors.bending_stiffness": [-0.1, 0.0, 0.1]}},
         "grid 2 x 3 + the nominal"),
        ({"grid": {"predictor.n_modes": [1, 2]}, "sweep": {"loop.delay": [0.005, 0.01]}},
         "grid 2 x (1 base + 2 sweep levels), the nominal a grid point"),
        ({"sweep": {"loop.delay": [0.005, 0.01]}}, "(1 base + 2 sweep levels), the "
         "nominal the base"),
    ],
)
def test_the_max_cases_count_is_the_studys_own(axes, text) -> None:
    """Issue 22 item 13: a 3 x 3 grid through the base "has 10 cases"; it has 9. The count
    of the message (from the axes, before any case is built) is the study's n_cases."""
    data = {"name": "count", "plant": "reduced", **axes}
    n = study_from_dict(data).n_cases
    with pytest.raises(InputError, match=rf"^max_cases: study 'count' has {n} cases "
                       rf"\({re.escape(text)}\), more than max_cases = {n - 1}"):
        study_from_dict(data, max_cases=n - 1)
    assert study_from_dict(data, max_cases=n).n_cases == n == len(study_from_dict(data).cases())


def test_a_study_above_max_cases_fails_at_once_with_its_count(tmp_path) -> None:
    values = ", ".join(f"{v / 1000:.3f}" for v in range(1, 101))
    text = f"""
name = "huge"
[grid]
"predictor.errors.bending_stiffness" = [{values}]
"predictor.errors.hub_inertia" = [{values}]
"predictor.errors.torque_constant" = [{values}]
"""
    path = _study(tmp_path, text)
    with pytest.raises(
        InputError,
        match=r"max_cases: study 'huge' has 1,000,001 cases "
        r"\(grid 100 x 100 x 100 \+ the nominal\), more than max_cases = 100,000",
    ):
        load_study(path)
    small = text.replace("[grid]", "[grid]\n").split('"predictor.errors.torque_constant"')[0]
    with pytest.raises(InputError, match="10,001 cases"):
        load_study(_study(tmp_path, small, "small.toml"), max_cases=10_000)
    spec = load_study(_study(tmp_path, small, "small.toml"), max_cases=10_001)
    assert spec.n_cases == 10_001
    it = spec.iter_cases()  # lazy: the cases are built one by one
    assert next(it).label == "nominal" and next(it).config["predictor"]["errors"][
        "bending_stiffness"
    ] == pytest.approx(0.001)


def test_monte_carlo_is_seeded(tmp_path) -> None:
    text = """
name = "mc"
plant = "reduced"
[monte_carlo]
n_cases = 5
seed = 3
[monte_carlo.distributions]
"predictor.errors.hub_inertia" = { kind = "normal", std = 0.1 }
"predictor.errors.torque_constant" = { kind = "uniform", low = -0.1, high = 0.1 }
"""
    a = load_study(_study(tmp_path, text)).cases()
    b = load_study(_study(tmp_path, text)).cases()
    c = load_study(_study(tmp_path, text.replace("seed = 3", "seed = 4"))).cases()
    assert [x.case_id for x in a] == [x.case_id for x in b]
    assert [x.case_id for x in a] != [x.case_id for x in c]
    values = [x.variation["predictor.errors.torque_constant"] for x in a[1:]]
    assert len(values) == 5 and all(-0.1 <= v <= 0.1 for v in values)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ('name = "x"\ncolour = 1\n', "colour: unknown key"),
        ('name = "a b"\n', "name: must be a non-empty folder name"),
        ('name = "x"\n[predictor]\nmodes = 2\n', "predictor.modes: unknown key"),
        (
            'name = "x"\n[grid]\n"predictor.nmodes" = [1]\n',
            "grid.predictor.nmodes: not a configuration key",
        ),
        (
            'name = "x"\n[grid]\n"predictor.errors.EI" = [0.1]\n',
            "grid.predictor.errors.EI: unknown parameter error",
        ),
        ('name = "x"\n[grid]\n"controller" = [1]\n', "grid.controller: names a table"),
        ('name = "x"\n[grid]\n"predictor.n_modes" = []\n', "non-empty list"),
        ('name = "x"\n[report]\nmetrics = ["speed"]\n', "unknown metric 'speed'"),
        (
            'name = "x"\n[monte_carlo]\nn_cases = 2\n[monte_carlo.distributions]\n'
            '"predictor.errors.hub_inertia" = { kind = "cauchy" }\n',
            "monte_carlo.distributions.predictor.errors.hub_inertia",
        ),
        ('name = "x"\n[truth.beam]\nlength = -1.0\n', "truth.beam.length"),
        (
            'name = "x"\n[grid]\n"predictor.n_modes" = [1, 0]\n',
            r"grid.predictor.n_modes\[1\] = 0: predictor.n_modes: must be an integer >= 1",
        ),
        (
            'name = "x"\n[controller]\np = 70\n[grid]\n"controller.m" = [80]\n',
            "controller.m: must not exceed controller.p = 70, got 80",
        ),
        (
            'name = "x"\n[grid]\n"predictor.errors.hub_inertia" = [-1.5]\n',
            "must be a relative error > -1",
        ),
        ('name = "x"\nplant = "truth"\n', "plant: must be one of"),
        ('name = "x"\n[manoeuvre]\nduration = 0.0\n', "manoeuvre.duration: must be > 0"),
        # Issue 9, item 5: each of these passed validation and then failed every case.
        ('name = "x"\n[manoeuvre]\nseed = -5\n', "manoeuvre.seed: must be an integer >= 0, got -5"),
        (
            'name = "x"\n[manoeuvre]\nnoise_std = [-1, "a"]\n',
            "manoeuvre.noise_std: must be numbers >= 0 in V, one per plant output",
        ),
        (
            'name = "x"\n[manoeuvre]\nnoise_std = [nan, 0]\n',
            "manoeuvre.noise_std: must be numbers >= 0 in V, one per plant output",
        ),
        (
            'name = "x"\n[manoeuvre]\nnoise_std = [1e-3]\n',
            r"manoeuvre.noise_std: must be 2 numbers >= 0 in V \(one per output of the 'fem'",
        ),
        ('name = "x"\nprocess_modes = 0\n', "process_modes: must be an integer >= 1, got 0"),
        ('name = "x"\nfem_elements = 0\n', "fem_elements: must be an integer >= 1, got 0"),
        ('name = "x"\nfem_elements = 3\n', "fem_elements: must be at least"),
        (
            'name = "x"\n[manoeuvre]\nduration = 1.005\n',
            "manoeuvre.duration: must be a whole number of samples of controller.Ts",
        ),
        ('name = "x"\n[manoeuvre]\nduration = 1e9\n', "manoeuvre.duration: a run of 1e\\+09 s"),
        (
            'name = "x"\n[grid]\n"manoeuvre.seed" = [1, -5]\n',
            r"grid.manoeuvre.seed\[1\] = -5: manoeuvre.seed",
        ),
        (
            'name = "x"\n[grid]\n"controller.output_weights" = [[1, -1]]\n',
            "controller.output_weights: must be >= 0",
        ),
        # Issue 9, item 6: these were TypeError / AttributeError tracebacks.
        ('name = "x"\ntruth = 5\n', "truth: must be a table, got 5"),
        ('name = "x"\n[predictor]\nerrors = 5\n', "predictor.errors: must be a table, got 5"),
        ('name = "x"\n[grid]\n"truth" = [1, 2]\n', "grid.truth: names a table"),
        (
            'name = "x"\n[grid]\n"truth.beam.colour" = [1]\n',
            "grid.truth.beam.colour: not a configuration key",
        ),
        (
            'name = "x"\n[grid]\n"truth.beam.length" = ["long"]\n',
            "truth.beam.length: must be a real number",
        ),
        ('name = "x"\ngrid = 3\n', "grid: must be a table"),
        ('name = "x"\n[controller]\np = 2.5\n', "controller.p: must be an integer"),
        (
            'name = "x"\n[grid]\n"predictor.static_correction" = [0, 1]\n',
            "predictor.static_correction: must be true or false, got 0",
        ),
        # Keys that constrain each other, in combination (each value alone is valid).
        (
            'name = "x"\n[grid]\n"truth.beam.length" = [1.0, 0.3]\n'
            '"truth.sensor.length" = [0.1, 0.29]\n',
            "grid: the case with truth.beam.length = 0.3, truth.sensor.length = 0.29: "
            "truth.sensor.length",
        ),
        (
            'name = "x"\n[controller]\nm = 3\n[grid]\n"controller.p" = [70, 4]\n'
            '"controller.m" = [3, 6]\n',
            "controller.p = 4, controller.m = 6: controller.m: must not exceed",
        ),
        # Monte Carlo draws checked through their extremes.
        (
            'name = "x"\n[monte_carlo]\nn_cases = 200\n[monte_carlo.distributions]\n'
            '"predictor.errors.hub_inertia" = { kind = "normal", std = 0.8 }\n',
            "monte_carlo.distributions.predictor.errors.hub_inertia: draws reach -",
        ),
        (
            'name = "x"\n[monte_carlo]\nn_cases = 2\n[monte_carlo.distributions]\n'
            '"predictor.n_modes" = { kind = "normal", std = 0.8 }\n',
            "only real-valued keys can be drawn",
        ),
    ],
)
def test_invalid_studies_fail_at_load_naming_the_key(tmp_path, text, message) -> None:
    with pytest.raises(InputError, match=message):
        load_study(_study(tmp_path, text))


def test_type_errors_are_input_type_errors(tmp_path) -> None:
    with pytest.raises(InputTypeError):
        load_study(_study(tmp_path, 'name = "x"\ntruth = 5\n'))
    with pytest.raises(InputTypeError):
        load_study(_study(tmp_path, 'name = "x"\n[grid]\n"predictor.n_modes" = ["two"]\n'))


def test_the_static_correction_key_reaches_the_predictor() -> None:
    """predictor.static_correction builds the corrected model (docs/modeling.md S1): its
    discrete predictor carries the previous input (2 more states), the default does not."""
    from studies.build import build_run

    plain = build_run(RunSpec.from_dict({"plant": "reduced", "predictor": {"n_modes": 2}}))
    corrected = build_run(
        RunSpec.from_dict(
            {"plant": "reduced", "predictor": {"n_modes": 2, "static_correction": True}}
        )
    )
    assert plain.predictor.static_correction is False
    assert corrected.predictor.static_correction is True
    n_plain, n_corrected = (r.controller.estimator.A.shape[0] for r in (plain, corrected))
    assert n_corrected == n_plain + 2
    assert case_id(plain.config) != case_id(corrected.config)


def test_repeated_grid_values_are_merged_with_a_note() -> None:
    spec = study_from_dict({"name": "x", "plant": "reduced", "grid": {"truth.tip_mass": [0, 0.0]}})
    assert spec.grid == {"truth.tip_mass": [0.0]}
    assert spec.notes == ("grid.truth.tip_mass: 0.0 repeats a value of the list; run once",)


def test_case_is_deterministic_and_picklable(tmp_path) -> None:
    import pickle

    config = load_study(_study(tmp_path, TINY)).cases()[1].config
    a = run_case(pickle.loads(pickle.dumps(config)))
    b = run_case(config)
    # Same numbers to 1e-9 relative. Not always bitwise: fresh MPC objects in one process
    # were seen to differ by ~2e-11 V in 50 V commands now and then (ProxSuite's
    # warm-started solve differs by ~1e-14 V at equal inputs; see _assert_same_results).
    _assert_same_results([a], [b])
    assert a["status"] == "ok" and a["case_id"] == case_id(config)
    assert a["metrics"]["bound_violations"] == 0
    pickle.dumps(a)


def test_deliberately_unstable_case_is_classified(tmp_path) -> None:
    # The PI is tuned for a motor 10 times weaker than the real one: its gains are 10
    # times too high and the loop excites the beam until w(L) passes 0.3 L (criterion 3 of
    # case.py). (The MPC with the defaults of issue 13 rides out even a sensor believed 20
    # times less sensitive than it is, this test's earlier case.)
    spec = study_from_dict(
        {
            "name": "unstable",
            "plant": "reduced",
            "manoeuvre": {"duration": 3.0},
            "controller": {"kind": "pi"},
            "predictor": {"errors": {"torque_constant": -0.9}},
        }
    )
    result = run_case(spec.cases()[0].config)
    assert result["status"] == "unstable"
    assert "diverged: |w(L)|" in result["reason"] and "> 0.3 L" in result["reason"]
    assert result["metrics"] is not None  # what ran before the stop is measured
    assert result["metrics"]["peak_tip_deflection_m"] > 0.3


def test_failed_case_is_recorded_and_the_sweep_goes_on(tmp_path, monkeypatch) -> None:
    spec = load_study(_study(tmp_path, TINY))
    bad = spec.cases()[2].case_id
    real = case_module._simulate

    def flaky(run, shape_interval):
        if run.run_id() == bad:
            raise RuntimeError("Newton iteration did not converge at t = 0.42 s")
        return real(run, shape_interval)

    monkeypatch.setattr(case_module, "_simulate", flaky)
    results = run_study(spec, tmp_path / "out", workers=1, progress=False)
    statuses = {r["case_id"]: r["status"] for r in results}
    assert statuses[bad] == "failed"
    assert sum(s == "ok" for s in statuses.values()) == 4
    failed = next(r for r in results if r["case_id"] == bad)
    assert "RuntimeError: Newton iteration did not converge" in failed["reason"]
    assert failed["trajectory"] is None and failed["metrics"] is None
    log = [json.loads(line) for line in (tmp_path / "out" / "log.jsonl").read_text().splitlines()]
    (entry,) = [e for e in log if e["case_id"] == bad]
    assert "Newton iteration did not converge" in entry["traceback"]


def test_on_case_hears_every_saved_case_and_a_failing_listener_is_dropped(tmp_path, capsys):
    spec = load_study(_study(tmp_path, TINY))
    heard: list[tuple[str, bool, int, int]] = []

    def listener(record, trajectory, counts, total):
        heard.append((record["case_id"], trajectory.is_file(), sum(counts.values()), total))

    run_study(spec, tmp_path / "a", workers=1, progress=False, on_case=listener)
    assert sorted(h[0] for h in heard) == sorted(c.case_id for c in spec.iter_cases())
    assert all(h[1] for h in heard)  # called after the trajectory is on disk
    assert [h[2] for h in heard] == [1, 2, 3, 4, 5] and {h[3] for h in heard} == {5}

    calls = []

    def broken(record, trajectory, counts, total):
        calls.append(record["case_id"])
        raise ConnectionError("viewer gone")

    results = run_study(spec, tmp_path / "b", workers=1, progress=False, on_case=broken)
    assert len(calls) == 1 and results.counts["ok"] == 5  # dropped after the first failure
    assert "on_case listener failed (ConnectionError: viewer gone); ignored" in (
        capsys.readouterr().err
    )


def test_parallel_equals_serial(tmp_path) -> None:
    spec = load_study(_study(tmp_path, TINY))
    serial = run_study(spec, tmp_path / "serial", workers=1, progress=False)
    parallel = run_study(spec, tmp_path / "parallel", workers=2, progress=False)
    _assert_same_results(serial, parallel)


def test_dask_local_cluster_equals_local_run(tmp_path) -> None:
    distributed = pytest.importorskip("dask.distributed")
    spec = load_study(_study(tmp_path, TINY))
    local = run_study(spec, tmp_path / "local", workers=1, progress=False)
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        remote = run_study(
            spec, tmp_path / "dask", scheduler=cluster.scheduler_address, progress=False
        )
    _assert_same_results(remote, local)
    log = [json.loads(line) for line in (tmp_path / "dask" / "log.jsonl").read_text().splitlines()]
    assert {entry["where"] for entry in log} == {f"dask:{cluster.scheduler_address}"}


def test_resume_after_kill_computes_no_case_twice(tmp_path) -> None:
    # A study whose cases take a while (8 cases on one worker); kill the CLI once two
    # results are on disk, run it again, and check every case was completed exactly once.
    text = """
name = "resume"
plant = "reduced"
[manoeuvre]
duration = 12.0
[grid]
"predictor.errors.bending_stiffness" = [-0.3, -0.1, 0.1, 0.3]
"predictor.errors.hub_inertia" = [-0.2, 0.2]
"""
    path = _study(tmp_path, text)
    out = tmp_path / "results"
    cases_dir = out / "resume" / "cases"
    cmd = [sys.executable, "-m", "studies", "mismatch", str(path), "--out", str(out)]
    cmd += ["--workers", "1", "--quiet", "--no-recording"]
    proc = subprocess.Popen(cmd)
    deadline = time.time() + 60
    while time.time() < deadline:
        if cases_dir.exists() and len(list(cases_dir.glob("*.json"))) >= 2:
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    first = {p.name: p.read_text() for p in cases_dir.glob("*.json")}
    assert 2 <= len(first) < 9
    assert subprocess.run(cmd, check=False).returncode == 0
    log = [json.loads(line) for line in (out / "resume" / "log.jsonl").read_text().splitlines()]
    ids = [entry["case_id"] for entry in log]
    assert len(ids) == len(set(ids)) == 9  # nominal + 8, each completed once
    for name, text_before in first.items():  # results of the first run are untouched
        assert (cases_dir / name).read_text() == text_before
    assert (out / "resume" / "report.md").exists()


def test_cli_end_to_end_on_a_tiny_study(tmp_path, capsys) -> None:
    from studies.cli import main

    path = _study(tmp_path, TINY)
    assert main(["mismatch", str(path), "--out", str(tmp_path / "r"), "--workers", "2"]) == 0
    err = capsys.readouterr().err
    assert "5 cases: 5 ok, 0 unstable, 0 failed" in err
    out = tmp_path / "r" / "tiny"
    assert (out / "report.md").exists() and (out / "cases.csv").exists()
    # CLI flags override the file; an invalid override names its key.
    assert main(["mismatch", str(path), "--out", str(tmp_path / "r2"), "--duration", "-1"]) == 2
    assert "error: manoeuvre.duration: must be > 0 s, got -1.0" in capsys.readouterr().err
    assert main(["mismatch", str(path), "--out", str(tmp_path / "r2"), "--fem-elements", "-3"]) == 2
    assert "error: fem_elements: must be an integer >= 1, got -3" in capsys.readouterr().err
    assert main(["mismatch", str(path), "--out", str(tmp_path / "r2"), "--duration", "1.005"]) == 2
    assert "manoeuvre.duration: must be a whole number of samples" in capsys.readouterr().err
    assert main(["mismatch", str(path), "--out", str(tmp_path / "r2"), "--max-cases", "4"]) == 2
    assert "error: max_cases: study 'tiny' has 5 cases" in capsys.readouterr().err
    assert main(["mismatch", str(tmp_path / "none.toml")]) == 2
    assert "study file not found" in capsys.readouterr().err


def test_shipped_studies_are_valid() -> None:
    folder = Path(__file__).parents[1] / "studies" / "configs"
    paths = sorted(folder.glob("*.toml"))
    assert len(paths) >= 3
    for path in paths:
        spec = load_study(path)
        cases = spec.cases()
        assert len(cases) >= 2 and len(cases) == spec.n_cases


def test_a_study_without_variations_has_one_case(tmp_path) -> None:
    spec = study_from_dict({"name": "single", "plant": "reduced"})
    assert [c.label for c in spec.cases()] == ["nominal"]


def test_results_of_other_code_are_recomputed(tmp_path, monkeypatch) -> None:
    spec = load_study(_study(tmp_path, TINY))
    out = tmp_path / "out"
    run_study(spec, out, workers=1, progress=False)
    stale = out / "cases" / f"{spec.cases()[1].case_id}.json"
    data = json.loads(stale.read_text())
    data["model_version"] = 0  # simulated with an earlier model
    stale.write_text(json.dumps(data))
    seen = _count_runs(monkeypatch)
    run_study(spec, out, workers=1, progress=False)
    assert [case_id(c) for c in seen] == [spec.cases()[1].case_id]


def _reduced_outcome(errors: dict, **controller: Any) -> dict:
    """The result of the 4 s nominal case on the reduced truth with these predictor errors
    (and these controller settings)."""
    spec = study_from_dict(
        {
            "name": "outcome",
            "plant": "reduced",
            "manoeuvre": {"duration": 4.0},
            "predictor": {"errors": errors},
            "controller": controller,
        }
    )
    return run_case(spec.cases()[0].config)


def test_sustained_oscillation_is_classified_unstable() -> None:
    # The predictor believes the motor 10 times weaker than it is: the loop does not
    # diverge (the amplifier limits hold it) but keeps oscillating at ~0.1 L (criterion 5).
    # A 40 % EI error, by contrast, leaves a decaying residual: ok. The design before issue
    # 21 (scale_to_rig = false): with the weights on the believed rig's scale the same
    # belief ends in an actuator limit cycle instead (criterion 6, 4.5 mm of tip).
    outcome = _reduced_outcome
    cycle = outcome({"torque_constant": -0.9}, scale_to_rig=False)
    assert cycle["status"] == "unstable"
    assert cycle["reason"].startswith("sustained oscillation (limit cycle)")
    assert cycle["metrics"]["residual_vibration_m"] > 0.01
    assert outcome({"bending_stiffness": 0.4})["status"] == "ok"


def test_an_actuator_limit_cycle_is_classified_unstable() -> None:
    # A predictor that believes the hub twice as heavy: the loop is linearly unstable
    # (docs/controller.md, growth 5.3 1/s), the amplifier limits hold it, v_m switches
    # between +-50 V (21 mean crossings in the last second measured) while the tip
    # oscillates at 5 mm RMS, below criterion 5's 1 % of L: criterion 6 must catch it. A
    # +50 % error (inside the robust set) settles: ok.
    outcome = _reduced_outcome
    cycle = outcome({"hub_inertia": 1.0})
    assert cycle["status"] == "unstable"
    assert cycle["reason"].startswith("sustained input oscillation (actuator limit cycle): v_m")
    assert cycle["metrics"]["residual_vibration_m"] < 0.01  # below criterion 5
    assert outcome({"hub_inertia": 0.5})["status"] == "ok"


def test_the_progress_bar_shows_the_total_and_the_outcomes(tmp_path) -> None:
    import io

    spec = load_study(_study(tmp_path, TINY))
    stream = io.StringIO()
    run_study(spec, tmp_path / "out", workers=1, stream=stream)
    text = stream.getvalue()
    assert "0/5" in text and "5/5" in text and "5 ok, 0 unstable, 0 failed" in text
    stream = io.StringIO()
    run_study(spec, tmp_path / "out", workers=1, stream=stream)  # nothing left to do
    assert stream.getvalue() == ""
