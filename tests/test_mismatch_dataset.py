"""The results table of a study: load_results, write_tables, read_study.

Reference: the case files themselves (the table must hold exactly what they say), on a
real study of the reduced truth with ok, unstable and failed cases (the failed one from
the runner's own failure path); and folders in the layout of before the
trajectories were saved, which must load too.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from study_folders import FABRICATED, fabricated_folder, full_metrics, run_folder

import studies.mismatch.case
from fem_plant.errors import InputError, RunError
from studies.metrics import metric_units
from studies.mismatch import (
    PARAMETER_ERRORS,
    STATUSES,
    SkippedCaseWarning,
    load_results,
    read_study,
    study_from_dict,
    write_tables,
)
from studies.trajectory import Trajectory

SENSOR = "predictor.errors.sensor_coefficient"
KU = "predictor.errors.torque_constant"
FIRST = ["case_id", "label", "nominal", "status", "reason"]
LAST = ["wall_time_s", "trajectory", "model_version", "evaluation"]


def _spec(name: str, **extra):
    return study_from_dict(
        {"name": name, "plant": "reduced", "manoeuvre": {"duration": 1.5}, **extra}
    )


@pytest.fixture(scope="module")
def study(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A 3 x 2 grid on the reduced truth (found by running it: with the MPC's ``robust``
    tuning the loop diverges only with the sensor coefficient -90 % and k_u +900 %
    together; the default ``balanced`` tuning holds that case; its move weights and p = 70
    given, as before issue 21: the rig-scaled move weight of the design procedure holds
    that case too), in which one case fails:
    its plant raises (injected), which the runner records as it does (the case function's
    failure, evaluated: status failed)."""
    spec = _spec(
        "table",
        controller={"tuning": "robust", "move_weights": [0.3, 0.55], "p": 70},
        grid={SENSOR: [-0.9, 0.0, 1.0], KU: [9.0, 0.0]},
    )
    out = run_folder(spec, tmp_path_factory.mktemp("table") / spec.name)
    case = next(c for c in spec.cases() if c.variation == {SENSOR: 1.0, KU: 9.0})

    def broken(*args, **kwargs):
        raise RunError("plant failed during sample 3 (t = 0.03 s): injected for the test")

    with pytest.MonkeyPatch.context() as monkeypatch:
        monkeypatch.setattr(studies.mismatch.case, "simulate_run", broken)
        simulation = studies.mismatch.case.simulate_case(case.run)
    evaluation = studies.mismatch.case.evaluate_case(case.run, None, simulation.failure)
    failed = {
        "case_id": case.case_id, "config": case.config, "status": evaluation.status.value,
        "reason": evaluation.reason, "metrics": None, "wall_time_s": simulation.wall_time_s,
        "label": case.label, "variation": case.variation, "trajectory": None,
        "model_version": studies.mismatch.case.MODEL_VERSION,
        "evaluation": studies.mismatch.case.evaluation_key(),
    }  # fmt: skip
    (out / "cases" / f"{case.case_id}.json").write_text(json.dumps(failed, default=float))
    (out / "cases" / f"{case.case_id}.npz").unlink()
    return out


def _case_files(out: Path) -> dict[str, dict]:
    return {p.stem: json.loads(p.read_text()) for p in (out / "cases").glob("*.json")}


def test_columns_in_order(study):
    table = load_results(study)
    assert list(table.columns[:5]) == FIRST
    assert list(table.columns[5:7]) == [SENSOR, KU], "the varied keys first"
    assert list(table.columns[-len(LAST) :]) == LAST
    metrics = list(metric_units())
    start = list(table.columns).index(metrics[0])
    assert list(table.columns[start : start + len(metrics)]) == metrics
    config_columns = list(table.columns[5:start])
    for key in (
        "plant", "process_modes", "predictor.n_modes", "predictor.coupling", "controller.Ts",
        "controller.p", "manoeuvre.duration", "manoeuvre.noise_std", "manoeuvre.seed",
        *(f"predictor.errors.{name}" for name in PARAMETER_ERRORS),
    ):  # fmt: skip
        assert key in config_columns, key
    assert table.attrs["varied_keys"] == [SENSOR, KU]


def test_dtypes(study):
    table = load_results(study)
    dtypes = table.dtypes
    assert isinstance(dtypes["status"], pd.CategoricalDtype)
    assert list(dtypes["status"].categories) == list(STATUSES)
    for name in ("case_id", "label", "reason", "plant", "predictor.coupling", "trajectory"):
        assert pd.api.types.is_string_dtype(dtypes[name]), name
    assert dtypes["nominal"] == "boolean"
    for name in (SENSOR, KU, "controller.Ts", "manoeuvre.duration", "wall_time_s"):
        assert dtypes[name] == np.float64, name
    for name in ("predictor.n_modes", "controller.p", "process_modes", "manoeuvre.seed"):
        assert dtypes[name] == "Int64", name
    for name, unit in metric_units().items():
        expected = {"count": "Int64", "bool": "boolean"}.get(unit, np.float64)
        assert dtypes[name] == expected, name
    # A list-valued key is JSON text; a key that is None everywhere is object.
    assert set(table["manoeuvre.noise_std"]) == {"[0.0, 0.0]"}
    # (fem_elements is 16 in the normal form the runner stores, so an Int64 column.)
    key = "controller.output_weights"
    assert dtypes[key] == np.dtype(object) and table[key].isna().all()


def test_values_equal_the_case_files(study):
    table = load_results(study).set_index("case_id")
    files = _case_files(study)
    assert set(table.index) == set(files)
    for cid, data in files.items():
        row = table.loc[cid]
        assert row["status"] == data["status"] and row["label"] == data["label"]
        assert (row["reason"] if isinstance(row["reason"], str) else None) == data["reason"]
        assert row["wall_time_s"] == data["wall_time_s"]
        errors = data["config"]["predictor"]["errors"]
        for key in (SENSOR, KU):
            assert row[key] == errors.get(key.rsplit(".", 1)[1], 0.0)
        for name in metric_units():
            value = (data["metrics"] or {}).get(name)
            if value is None or (isinstance(value, float) and math.isnan(value)):
                assert pd.isna(row[name]), (cid, name)
            else:
                assert row[name] == value, (cid, name)
        expected = f"cases/{data['trajectory']}" if data.get("trajectory") else None
        assert (row["trajectory"] if isinstance(row["trajectory"], str) else None) == expected


def test_failed_and_unstable_cases(study):
    table = load_results(study)
    counts = table.status.value_counts()
    assert (counts["ok"], counts["unstable"], counts["failed"]) == (4, 1, 1)
    failed = table[table.status == "failed"].iloc[0]
    assert (
        failed["reason"]
        == "RunError: plant failed during sample 3 (t = 0.03 s): injected for the test"
    )
    assert (failed[SENSOR], failed[KU]) == (1.0, 9.0)
    assert all(pd.isna(failed[m]) for m in metric_units()), "a failed case has no metrics"
    unstable = table[table.status == "unstable"].iloc[0]
    assert (unstable[SENSOR], unstable[KU]) == (-0.9, 9.0)
    assert "diverged" in unstable["reason"] and math.isfinite(unstable["peak_tip_deflection_m"])
    # Every saved trajectory loads and belongs to its case.
    for _, row in table.dropna(subset=["trajectory"]).iterrows():
        traj = Trajectory.load(study / row["trajectory"])
        assert traj.meta["case_id"] == row["case_id"]


def test_nominal_first_then_the_grid_order(study):
    table = load_results(study)
    assert table.nominal.tolist() == [True] + [False] * (len(table) - 1)
    assert table.loc[0, "label"] == "nominal"
    grid = table[table.label.str.contains("=")]
    assert list(zip(grid[SENSOR], grid[KU], strict=True)) == [
        (-0.9, 9.0), (-0.9, 0.0), (0.0, 9.0), (1.0, 9.0), (1.0, 0.0),
    ]  # fmt: skip


def test_write_tables_then_load_reads_the_parquet(study, tmp_path):
    out = tmp_path / "copy"
    shutil.copytree(study, out)
    written = write_tables(out)
    assert (out / "results.parquet").is_file() and (out / "cases.csv").is_file()
    again = load_results(out)
    pd.testing.assert_frame_equal(again, written)
    # cases.csv holds the same table (floats round-trip exactly).
    csv = pd.read_csv(out / "cases.csv")
    assert list(csv.columns) == list(written.columns)
    np.testing.assert_array_equal(csv["residual_vibration_m"], written["residual_vibration_m"])
    # The parquet is what load_results reads while the case files are unchanged: make it
    # differ from them (same fingerprint) and the difference shows.
    import pyarrow.parquet as pq

    table = pq.read_table(out / "results.parquet")
    frame = table.to_pandas()
    frame.loc[0, "label"] = "from the parquet"
    import pyarrow as pa

    patched = pa.Table.from_pandas(frame, preserve_index=False).replace_schema_metadata(
        table.schema.metadata
    )
    pq.write_table(patched, out / "results.parquet")
    assert load_results(out).loc[0, "label"] == "from the parquet"
    # A changed case file makes it stale: the case files are read again.
    path = out / "cases" / f"{written.loc[1, 'case_id']}.json"
    data = json.loads(path.read_text())
    data["wall_time_s"] = 123.0
    path.write_text(json.dumps(data))
    reread = load_results(out)
    assert reread.loc[0, "label"] == "nominal"
    assert 123.0 in reread["wall_time_s"].tolist()


def test_a_shipped_copy_without_case_files(study, tmp_path):
    out = tmp_path / "shipped"
    shutil.copytree(study, out)
    written = write_tables(out)
    shutil.rmtree(out / "cases")
    pd.testing.assert_frame_equal(load_results(out), written)


@pytest.mark.parametrize("damage", ["garbage", "half", "empty", "older version"])
def test_a_broken_table_without_case_files_is_an_error_naming_it(study, tmp_path, damage):
    """Issue 22 item 4: a half-written or garbage results.parquet with no case files loaded
    as an empty table without a word; it is the only copy of the results."""
    import pyarrow.parquet as pq

    out = tmp_path / "shipped"
    shutil.copytree(study, out)
    write_tables(out)
    shutil.rmtree(out / "cases")
    path = out / "results.parquet"
    data = path.read_bytes()
    if damage == "garbage":
        path.write_bytes(b"not a parquet file at all")
    elif damage == "half":
        path.write_bytes(data[: len(data) // 2])
    elif damage == "empty":
        path.write_bytes(b"")
    else:
        table = pq.read_table(path)
        meta = json.loads(table.schema.metadata[b"flexlink_mpc"])
        meta["version"] = "flexlink-mpc results table v1"
        table = table.replace_schema_metadata({b"flexlink_mpc": json.dumps(meta).encode()})
        pq.write_table(table, path)
    with pytest.raises(InputError) as caught:
        load_results(out)
    text = str(caught.value)
    assert text.startswith(f"{path}: ")
    assert f"there are no case files in {out / 'cases'} to rebuild it from" in text
    if damage == "older version":
        assert "a table of version 'flexlink-mpc results table v1'" in text
    else:
        assert "not a results table" in text


def test_unreadable_and_incomplete_files_are_skipped_with_a_warning(study, tmp_path):
    out = tmp_path / "broken"
    shutil.copytree(study, out)
    n = len(load_results(out))
    cases = out / "cases"
    (cases / "aaaaaaaaaaaa.json").write_text('{"case_id": "aaaaaaaaaaaa", "status": ')
    (cases / "bbbbbbbbbbbb.json").write_text(json.dumps({"case_id": "bbbbbbbbbbbb"}))
    (cases / "cccccccccccc.json").write_text(
        json.dumps({"case_id": "cccccccccccc", "status": "ok", "config": {}, "metrics": None})
    )
    (cases / "dddddddddddd.json").write_text(json.dumps({"case_id": "other", "status": "ok"}))
    (cases / ".eeeeeeeeeeee.123.tmp").write_text("{")  # a write in flight: not a case file
    with pytest.warns(SkippedCaseWarning) as caught:
        table = load_results(out)
    messages = [str(w.message) for w in caught]
    assert len(table) == n
    for name, why in (
        ("aaaaaaaaaaaa", "not readable as JSON"),
        ("bbbbbbbbbbbb", "status None"),
        ("cccccccccccc", "an ok case without metrics"),
        ("dddddddddddd", "case_id 'other' does not match the file name"),
    ):
        assert any(f"{name}.json: skipped ({why}" in m for m in messages), (name, messages)
    assert len(messages) == 4
    with pytest.warns(SkippedCaseWarning):  # the stored table warns about them too
        write_tables(out)
    with pytest.warns(SkippedCaseWarning):
        assert len(load_results(out)) == n


def test_case_files_of_another_definition_of_the_study_are_left_out(study, tmp_path):
    """After the study file changed (another grid value, another duration), the earlier
    case files stay in cases/: they are not rows of this study's table."""
    out = tmp_path / "changed"
    shutil.copytree(study, out)
    table = load_results(out)
    files = _case_files(out)
    for cid, change in (("aaaaaaaaaaa1", ("sensor_coefficient", 0.5)), ("aaaaaaaaaaa2", None)):
        data = json.loads(json.dumps(files[table.loc[0, "case_id"]]))  # the nominal's
        data["case_id"], data["label"] = cid, "earlier"
        if change:
            data["config"]["predictor"]["errors"][change[0]] = change[1]
        else:
            data["config"]["manoeuvre"]["duration"] = 3.0
        (out / "cases" / f"{cid}.json").write_text(json.dumps(data))
    with pytest.warns(SkippedCaseWarning, match=r"aaaaaaaaaaa1.json, aaaaaaaaaaa2.json: skipped"):
        again = load_results(out)
    pd.testing.assert_frame_equal(again, table)
    assert sorted(again.attrs["skipped"]) == ["aaaaaaaaaaa1.json", "aaaaaaaaaaa2.json"]


def test_membership_is_by_the_studys_case_ids(study, tmp_path):
    """study.json lists the study's case ids (the runner writes them after its scan): a
    case file whose id is not listed is no row, even with the nominal's very configuration
    (a copy from another results folder), and the order is the listed one."""
    listed = read_study(study)
    assert listed["ids_listed"] and listed["case_order"][0] == load_results(study).case_id[0]
    out = tmp_path / "copied"
    shutil.copytree(study, out)
    table = load_results(out)
    nominal = _case_files(out)[table.loc[0, "case_id"]]
    copy = dict(nominal, case_id="bbbbbbbbbbb1")
    (out / "cases" / "bbbbbbbbbbb1.json").write_text(json.dumps(copy))
    with pytest.warns(SkippedCaseWarning, match=r"bbbbbbbbbbb1.json: skipped"):
        again = load_results(out)
    pd.testing.assert_frame_equal(again, table)
    assert again["case_id"].tolist() == list(dict.fromkeys(listed["case_order"]))


def test_membership_without_case_ids_across_plant_kinds(tmp_path):
    """Results of the previous version (study.json without case ids) fall back to the
    configuration rule. A grid over the plant kind from a FEM base (the shipped
    manoeuvre_speed study's shape): the reduced rows have process_modes, which the base
    lacks, and lack fem_elements, which it has; neither makes them foreign (they did,
    leaving 4 of its 8 cases out of the table, before this rule)."""
    spec = study_from_dict(
        {"name": "kinds", "plant": "fem", "manoeuvre": {"duration": 1.0},
         "grid": {"manoeuvre.move_time": [0.3, 0.5], "plant": ["reduced", "fem"]}}
    )  # fmt: skip
    out = fabricated_folder(spec, tmp_path / "kinds", lambda v: full_metrics(), ids_listed=False)
    assert not read_study(out)["ids_listed"]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        table = load_results(out)
    assert len(table) == len({c.case_id for c in spec.cases()}) == 5
    assert table.nominal.tolist() == [True, False, False, False, False]
    assert set(table["plant"]) == {"reduced", "fem"}
    assert table.loc[table.plant == "reduced", "fem_elements"].isna().all()
    assert table.loc[table.plant == "fem", "process_modes"].isna().all()


def test_results_of_before_the_saved_trajectories_load(tmp_path):
    """The earlier layout: study.json with a 'cases' map and no format; case files without
    'variation' and 'trajectory'. Chosen: they are read as they are (no migration); the
    runner's model version recomputes them on the next run anyway."""
    uniform = {"kind": "uniform", "low": -0.2, "high": 0.2}
    mc = {"n_cases": 3, "seed": 1, "distributions": {KU: uniform}}
    spec = _spec("old", grid={SENSOR: [-0.5, 0.5]}, monte_carlo=mc)
    out = fabricated_folder(spec, tmp_path / "old", lambda v: full_metrics(), old_format=True)
    study = read_study(out)
    assert study["varied_keys"] == [SENSOR, KU]
    assert study["n_cases"] == len({c.case_id for c in spec.cases()}) == 7
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        table = load_results(out)
    assert table["trajectory"].isna().all()
    # The order is the study's, from the 'cases' map.
    order = list(dict.fromkeys(c.case_id for c in spec.cases()))
    assert table["case_id"].tolist() == order


def test_not_a_results_folder(tmp_path):
    with pytest.raises(FileNotFoundError, match=r"no study\.json"):
        load_results(tmp_path)
    (tmp_path / "study.json").write_text("[]")
    with pytest.raises(ValueError, match="not a study description"):
        load_results(tmp_path)


def test_loads_without_writing(study, tmp_path):
    out = tmp_path / "read_only"
    shutil.copytree(study, out)
    before = sorted(os.listdir(out))
    load_results(out)
    assert sorted(os.listdir(out)) == before


def test_resuming_a_study_with_results_of_before_this_change(tmp_path):
    """Results of an earlier model version in the earlier layout: the runner computes every
    case again on resume (nothing is migrated), and the table then holds the new results,
    one row per case."""
    from studies.mismatch import run_study

    spec = _spec("resume", grid={SENSOR: [-0.5, 0.5]})
    out = fabricated_folder(spec, tmp_path / "resume", lambda v: full_metrics(), old_format=True)
    before = load_results(out)
    assert (before["model_version"] == FABRICATED).all()
    assert (before["residual_vibration_m"] == 1.0).all()
    run_study(spec, out, workers=1, progress=False)
    after = load_results(out)
    assert len(after) == len(before) == 3
    assert (after["model_version"] != FABRICATED).all(), "every case was computed again"
    assert (after["residual_vibration_m"] != 1.0).all()
    assert after.status.eq("ok").all()


def test_configurations_in_normal_form(study, tmp_path):
    """The runner may store configurations in a normal form (the truth rig complete, every
    parameter error listed): the table then has a column per rig field, and the same rows."""
    from fem_plant.rig import RigSpec

    out = tmp_path / "normal"
    shutil.copytree(study, out)
    rig = RigSpec.paper().to_dict()

    def normal(config: dict) -> dict:
        config = json.loads(json.dumps(config))
        config["truth"] = rig
        config["predictor"]["errors"] = {
            name: config["predictor"]["errors"].get(name, 0.0) for name in PARAMETER_ERRORS
        }
        return config

    data = json.loads((out / "study.json").read_text())
    data["base"] = normal(data["base"])
    (out / "study.json").write_text(json.dumps(data))
    for path in (out / "cases").glob("*.json"):
        record = json.loads(path.read_text())
        record["config"] = normal(record["config"])
        path.write_text(json.dumps(record))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        table = load_results(out)
    reference = load_results(study)
    assert table.case_id.tolist() == reference.case_id.tolist()
    assert table.nominal.tolist() == reference.nominal.tolist()
    assert table["truth.beam.length"].eq(1.0).all() and table["truth.sensor.face_sign"].eq(-1).all()
    assert table.dtypes["truth.sensor.face_sign"] == "Int64"
