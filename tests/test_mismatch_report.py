"""The mismatch-study report: a function of the results table and the saved trajectories.

Two kinds of input, both written as results folders in the runner's layout
(tests/study_folders.py). A small real study on the reduced (linear, 4-mode) truth, with
its trajectories, checks the whole report from genuine results, including the summary
recording, and that the report never simulates. Fabricated results (metrics given by a
formula of the varied values, statuses chosen) check the ranking and the stability
boundary against answers known by construction, and the degenerate inputs (all failed,
one case, no results, NaN metrics, string and integer values, the older layout).
"""

from __future__ import annotations

import math
import re
import shutil
import subprocess
import sys
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest
from study_folders import fabricated_folder, full_metrics, run_folder

import studies.build
import studies.harness
import studies.mismatch
import studies.mismatch.case
import studies.mismatch.runner
from studies.mismatch import StudySpec, load_results, read_study, study_from_dict
from studies.mismatch.report import (
    fill_defaults,
    rank_parameters,
    stability_boundaries,
    study_parameters,
    write_report,
)

EI = "predictor.errors.bending_stiffness"
JH = "predictor.errors.hub_inertia"
KU = "predictor.errors.torque_constant"
SENSOR = "predictor.errors.sensor_coefficient"

SECTIONS = (
    "## Setup",
    "## What varied",
    "## Findings",
    "## Outcomes",
    "## Cases",
    "## Sensitivity",
    "## Ranking: which mismatch costs most",
    "## Stability boundary",
    "## Best, nominal and worst cases",
)


#: The MPC tuning whose loop diverges in the sensor/k_u grid (docs/controller.md).
ROBUST = {"tuning": "robust"}
#: The robust tuning with its move weights given (so not put on the predictor's scale,
#: issue 21): the real study below needs an unstable case, the predictor's k_u 10 times
#: too large with a sensor coefficient error -90 %, which the rig-scaled motor move weight
#: (studies.mpc_design.move_weight_factor: 10 times the tuning's on that belief) avoids.
ROBUST_GIVEN = {"tuning": "robust", "move_weights": [0.3, 0.55]}


def _spec(name: str, **extra: Any) -> StudySpec:
    data = {"name": name, "plant": "reduced", "manoeuvre": {"duration": 1.5}, **extra}
    return study_from_dict(data)


def _analyse(out: Path) -> tuple[pd.DataFrame, dict, list]:
    study = read_study(out)
    table = fill_defaults(load_results(out), study)
    return table, study, study_parameters(table, study)


def _ranking(out: Path) -> pd.DataFrame:
    table, study, params = _analyse(out)
    return rank_parameters(table, study, params)


def _boundaries(out: Path) -> list[dict]:
    table, study, params = _analyse(out)
    return stability_boundaries(table, study, params).to_dict("records")


def _rerun_cli() -> str | None:
    beside = Path(sys.executable).with_name("rerun")
    return str(beside) if beside.exists() else shutil.which("rerun")


def _figure_links(report: Path) -> list[str]:
    return re.findall(r"!\[[^\]]*\]\(([^)]+)\)", report.read_text())


def _no_simulation(monkeypatch: pytest.MonkeyPatch) -> None:
    """Make every way of running or building a case raise."""

    def refuse(*args: Any, **kwargs: Any) -> None:
        raise AssertionError("the report ran or built a case")

    for module, name in (
        (studies.harness, "simulate"),
        (studies.build, "build_run"),
        (studies.build, "build_controller"),
        (studies.build, "build_plant"),
        (studies.mismatch.case, "simulate_run"),
        (studies.mismatch.case, "build_run"),
        (studies.mismatch.case, "run_case"),
        (studies.mismatch.case, "build_case"),
        (studies.mismatch.case, "simulate_case"),
        (studies.mismatch, "run_case"),
        (studies.mismatch, "build_case"),
        (studies.mismatch, "simulate_case"),
        (studies.mismatch.runner, "simulate_case"),
    ):
        monkeypatch.setattr(module, name, refuse)


# ---------------------------------------------------------------------------- real study
@pytest.fixture(scope="module")
def real_study(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A 3 x 2 grid of sensor-coefficient and k_u errors on the reduced truth.

    Found by running it: the 1-mode MPC with its ``robust`` tuning diverges on the reduced
    truth when the sensor coefficient is underestimated by 90 % and k_u overestimated
    tenfold together (neither alone), so the study has ok cases and an unstable one off
    the one-parameter slices (the default ``balanced`` tuning holds all six). The report
    is written with the simulator disabled.
    """
    spec = _spec(
        "real_grid",
        description="Sensor coefficient and k_u errors on the reduced truth (test).",
        controller=ROBUST_GIVEN,
        grid={SENSOR: [-0.9, 0.0, 1.0], KU: [0.0, 9.0]},
    )
    out = run_folder(spec, tmp_path_factory.mktemp("real") / spec.name)
    with pytest.MonkeyPatch.context() as monkeypatch:
        _no_simulation(monkeypatch)
        write_report(out, recording=True)
    return out


def test_the_guard_catches_a_report_that_simulates(real_study, monkeypatch):
    """The check above is real: a report that re-ran a case would fail under it."""
    _no_simulation(monkeypatch)
    config = read_study(real_study)["base"]
    with pytest.raises(AssertionError, match="the report ran or built a case"):
        studies.mismatch.run_case(config)


def test_report_has_every_section_and_its_files(real_study):
    out = real_study
    text = (out / "report.md").read_text()
    for section in SECTIONS:
        assert section in text, section
    assert "## Heat maps" in text, "a two-parameter grid has heat maps"
    assert "Sensor coefficient and k_u errors on the reduced truth (test)." in text
    links = _figure_links(out / "report.md")
    for metric in read_study(out)["metrics"]:
        assert f"figures/heatmap_{metric}.png" in links
    assert "figures/sensitivity_predictor_errors_torque_constant.png" in links
    assert "figures/sensitivity_predictor_errors_sensor_coefficient.png" in links
    assert "figures/summary_runs.png" in links
    for link in links:
        assert (out / link).is_file() and (out / link).stat().st_size > 1000, link
    for name in ("cases.csv", "results.parquet", "ranking.csv", "stability.csv", "summary.rrd"):
        assert (out / name).is_file(), name
    counts = load_results(out).status.value_counts()
    assert f"ok: {counts['ok']}, unstable: {counts['unstable']}, failed: 0" in text
    assert counts["unstable"] > 0 and counts["ok"] > 0, "the fixture needs both outcomes"
    assert "- " not in text.split("## Best, nominal and worst cases")[1], "no notes"


def test_real_study_findings_name_the_unstable_combination(real_study):
    text = (real_study / "report.md").read_text()
    findings = text.split("## Findings")[1].split("## Outcomes")[0]
    assert "1 unstable case(s) lie off the one-parameter slices" in findings
    assert "sensor coefficient error -90 %, k_u error +900 %" in findings
    assert "residual vibration of" in findings and re.search(r"\d+(\.\d+)? mm", findings)


def test_case_table_lists_every_case(real_study):
    table = load_results(real_study)
    section = (real_study / "report.md").read_text().split("## Cases")[1].split("##")[0]
    rows = [line for line in section.splitlines() if re.match(r"\| \d+ \|", line)]
    assert [re.search(r"`([0-9a-f]{12})`", r).group(1) for r in rows] == table.case_id.tolist()
    nominal = rows[0].split(" | ")
    assert nominal[1].endswith("nominal")
    rv = table.loc[0, "residual_vibration_m"] * 1e3
    assert f"{rv:.4g}" in rows[0], "residual vibration shown in mm"


def test_summary_recording_is_verified_by_rerun(real_study):
    text = (real_study / "report.md").read_text()
    assert "[summary.rrd](summary.rrd)" in text
    cli = _rerun_cli()
    if cli is None:
        pytest.skip("the rerun executable is not installed")
    rrd = str(real_study / "summary.rrd")
    result = subprocess.run([cli, "rrd", "verify", rrd], capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    printed = subprocess.run([cli, "rrd", "print", rrd], capture_output=True, text=True, timeout=60)
    assert printed.returncode == 0, printed.stderr
    for role in ("best", "nominal", "worst"):
        assert f"/theta/{role}" in printed.stdout, role


def test_best_and_worst_are_the_extreme_ok_cases(real_study):
    table = load_results(real_study)
    ok = table[table.status == "ok"]
    best = ok.loc[ok.residual_vibration_m.idxmin(), "case_id"]
    worst = ok.loc[ok.residual_vibration_m.idxmax(), "case_id"]
    section = (real_study / "report.md").read_text().split("## Best, nominal and worst cases")[1]
    assert re.search(rf"\| best \| [^|]+ \| `{best}`", section)
    assert re.search(rf"\| worst \| [^|]+ \| `{worst}`", section)
    assert "| nominal | nominal |" in section


def test_a_stale_trajectory_and_a_broken_case_file_are_noted(real_study, tmp_path):
    """The summary checks each saved trajectory against the table: the worst case's file
    replaced by the nominal case's gives another residual vibration, and the report says;
    an unreadable case file is left out, and counted."""
    out = tmp_path / "stale"
    shutil.copytree(real_study, out)
    table = load_results(out)
    ok = table[table.status == "ok"]
    worst = ok.loc[ok.residual_vibration_m.idxmax()]
    shutil.copy(out / table.loc[0, "trajectory"], out / worst["trajectory"])
    (out / "cases" / "0123456789ab.json").write_text("{")
    with pytest.warns(UserWarning, match="0123456789ab.json: skipped"):
        text = write_report(out, recording=False).read_text()
    assert f"case ({worst['case_id']}): its saved trajectory gives" in text
    assert "(a stale file?)" in text
    assert "- 1 file(s) in cases/ left out" in text


def test_a_shipped_copy_without_its_per_case_files(real_study, tmp_path):
    """docs/studies/ keeps the table, not the case files: the report is written from
    results.parquet and says how to get the trajectories back."""
    out = tmp_path / "shipped"
    shutil.copytree(real_study, out)
    shutil.rmtree(out / "cases")
    (out / "summary.rrd").unlink()
    text = write_report(out, recording=True).read_text()
    assert text.split("## Best")[0] == (real_study / "report.md").read_text().split("## Best")[0]
    assert "its trajectory cases/" in text and "is not here" in text
    assert "`python -m studies mismatch real_grid --out <this folder's parent>`" in text
    assert not (out / "summary.rrd").exists()


def test_fem_cases_record_their_beam_shapes(tmp_path, monkeypatch):
    """FEM truth (8 elements, 0.6 s): the saved trajectories carry beam shapes and the
    summary recording draws the deformed centre line from them, without simulating."""
    spec = study_from_dict(
        {"name": "fem", "plant": "fem", "fem_elements": 8, "manoeuvre": {"duration": 0.6},
         "grid": {EI: [0.2]}}
    )  # fmt: skip
    out = run_folder(spec, tmp_path / "fem", shape_interval=0.05)
    _no_simulation(monkeypatch)
    text = write_report(out, recording=True).read_text()
    assert "[summary.rrd](summary.rrd)" in text
    cli = _rerun_cli()
    if cli is None:
        pytest.skip("the rerun executable is not installed")
    printed = subprocess.run(
        [cli, "rrd", "print", str(out / "summary.rrd")], capture_output=True, text=True, timeout=60
    )
    assert printed.returncode == 0, printed.stderr
    assert "/beam/best/deformed/centre_line" in printed.stdout  # studies.recording layout


# ---------------------------------------------------------------------------- ranking
def _ei_jh_grid() -> StudySpec:
    return _spec("known", grid={EI: [-0.2, 0.0, 0.2], JH: [-0.2, 0.0, 0.2]})


def _known_metrics(v: dict[str, Any]) -> dict[str, Any]:
    """Residual vibration grows 5 %/% with |EI error|, 1 %/% with |J_h error|; settling
    time 0.1 %/% and 0.5 %/%: so EI ranks first for vibration, J_h for settling."""
    ei, jh = abs(v.get(EI, 0.0)), abs(v.get(JH, 0.0))
    return full_metrics(
        residual_vibration_m=1e-3 * (1 + 5 * ei + 1 * jh),
        settling_time_s=1.0 * (1 + 0.1 * ei + 0.5 * jh),
    )


def test_ranking_order_and_values_on_a_known_answer(tmp_path):
    ranking = _ranking(fabricated_folder(_ei_jh_grid(), tmp_path, _known_metrics))
    rv = ranking[ranking.metric == "residual_vibration_m"]
    st = ranking[ranking.metric == "settling_time_s"]
    assert rv.key.tolist() == [EI, JH]
    assert st.key.tolist() == [JH, EI]
    # Along the nominal slice the worst degradation is at |error| = 0.2: 5 * 0.2 = +100 %.
    np.testing.assert_allclose(rv.worst_degradation_percent, [100.0, 20.0])
    np.testing.assert_allclose(st.worst_degradation_percent, [10.0, 2.0])
    assert rv["rank"].tolist() == st["rank"].tolist() == [1, 2]
    assert ranking.slice.str.contains("(nominal)", regex=False).all()


def test_an_unstable_case_on_the_slice_ranks_first(tmp_path):
    def status(v: dict[str, Any]) -> str:
        return "unstable" if v.get(JH) == 0.2 and v.get(EI, 0.0) == 0.0 else "ok"

    ranking = _ranking(fabricated_folder(_ei_jh_grid(), tmp_path, _known_metrics, status))
    for metric in ("residual_vibration_m", "settling_time_s"):
        first = ranking[ranking.metric == metric].iloc[0]
        assert first.key == JH
        assert first.worst_degradation_percent == math.inf
        assert first.worst_at == "+20 %"
        assert first.unstable_on_slice == 1


def test_never_settled_counts_as_unbounded_for_settling_time_only(tmp_path):
    def metrics(v: dict[str, Any]) -> dict[str, Any]:
        m = _known_metrics(v)
        if v.get(EI) == -0.2 and v.get(JH, 0.0) == 0.0:
            m["settling_time_s"] = math.nan
        return m

    ranking = _ranking(fabricated_folder(_ei_jh_grid(), tmp_path, metrics))
    st = ranking[ranking.metric == "settling_time_s"].iloc[0]
    assert st.key == EI and st.worst_degradation_percent == math.inf
    assert st.worst_status == "never settled"
    rv = ranking[ranking.metric == "residual_vibration_m"].iloc[0]
    assert rv.worst_degradation_percent == pytest.approx(100.0)


def _mc_folder(out: Path) -> Path:
    spec = _spec(
        "mc",
        monte_carlo={
            "n_cases": 40,
            "seed": 7,
            "distributions": {
                KU: {"kind": "uniform", "low": -0.5, "high": 0.5},
                EI: {"kind": "normal", "std": 0.1},
            },
        },
    )
    noise = np.random.default_rng(1)

    def metrics(v: dict[str, Any]) -> dict[str, Any]:
        # Vibration grows with |k_u error| (both signs hurt); settling time with EI error.
        ku, ei = v.get(KU, 0.0), v.get(EI, 0.0)
        return full_metrics(
            residual_vibration_m=1e-3 * (1 + 4 * abs(ku)) + 1e-6 * noise.random(),
            settling_time_s=1.0 + 2.0 * ei + 1e-3 * noise.random(),
        )

    def status(v: dict[str, Any]) -> str:
        return "unstable" if v.get(KU, 0.0) < -0.45 else "ok"

    return fabricated_folder(spec, out, metrics, status)


def test_monte_carlo_ranking_by_spearman(tmp_path):
    ranking = _ranking(_mc_folder(tmp_path))
    rv = ranking[ranking.metric == "residual_vibration_m"].iloc[0]
    st = ranking[ranking.metric == "settling_time_s"].iloc[0]
    assert rv.key == KU and rv.dependence == "distance"
    assert rv.spearman_rho_distance > 0.9
    assert st.key == EI and st.dependence == "value"
    assert st.spearman_rho > 0.9
    # Fitted over the ok cases: settling time = 1 + 2 * EI error, i.e. 0.02 s per %.
    assert st.linear_slope == pytest.approx(2.0 / 100.0, rel=0.05)


def test_spearman_of_a_key_no_draw_varies_is_undefined_without_warnings():
    """A key the sweeps vary but the draws leave at its base, inf (a slew rate), is the
    same in every draw: no correlation (NaN), and no numpy or SciPy warning (the
    imperfections report printed 24 of them: np.ptp of inf values is NaN)."""
    from studies.mismatch.report.analysis import _spearman

    y = np.array([1.0, 3.0, np.inf, 2.0])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for x in (np.full(4, np.inf), np.full(4, 2.0)):
            rho, p = _spearman(x, y)
            assert math.isnan(rho) and math.isnan(p)
        rho, _ = _spearman(np.array([1.0, 2.0, 4.0, 3.0]), y)
    assert rho == pytest.approx(0.8)  # ranks (1, 2, 4, 3) vs (1, 3, 4, 2)


def test_monte_carlo_report(tmp_path):
    out = _mc_folder(tmp_path / "mc")
    report = write_report(out, recording=False)
    text = report.read_text()
    for section in SECTIONS:
        assert section in text, section
    assert "## Heat maps" not in text
    assert "Spearman" in text.split("## Findings")[1].split("## Outcomes")[0]
    assert sorted(_figure_links(report)) == sorted(
        f"figures/sensitivity_{k.replace('.', '_')}.png" for k in (KU, EI)
    )
    ku_row = _boundaries(out)[0]
    table = load_results(out)
    unstable = sorted(table.loc[table.status == "unstable", KU])
    assert ku_row["boundary_found"]
    assert ku_row["first_not_ok_below"] == unstable[-1], "the unstable sample nearest nominal"
    assert pd.isna(ku_row["first_not_ok_above"])
    assert "no trajectory was saved with" in text


# ---------------------------------------------------------------------------- stability
def test_stability_boundary_on_known_unstable_cases(tmp_path):
    """EI errors at or beyond -60 % and +40 % unstable on the nominal J_h slice; also one
    unstable case off that slice (J_h = +30 %), which must not move the EI boundary."""
    spec = _spec(
        "boundary", grid={EI: [-0.8, -0.6, -0.4, -0.2, 0.0, 0.2, 0.4, 0.6], JH: [0.0, 0.3]}
    )

    def status(v: dict[str, Any]) -> str:
        ei, jh = v.get(EI, 0.0), v.get(JH, 0.0)
        return "unstable" if ei <= -0.6 or ei >= 0.4 or (jh == 0.3 and ei == -0.2) else "ok"

    out = fabricated_folder(spec, tmp_path / "b", _known_metrics, status)
    ei_row, jh_row = _boundaries(out)
    assert ei_row["key"] == EI and ei_row["boundary_found"]
    assert (ei_row["ok_from"], ei_row["ok_to"]) == (-0.4, 0.2)
    assert (ei_row["first_not_ok_below"], ei_row["first_not_ok_above"]) == (-0.6, 0.4)
    assert ei_row["below_status"] == ei_row["above_status"] == "unstable"
    assert "every case ok from -40 % to +20 %" in ei_row["text"]
    assert "unstable at -60 % (below)" in ei_row["text"]
    assert "unstable at +40 % (above)" in ei_row["text"]
    # J_h along EI = 0: both values ok, no boundary inside the tested range.
    assert pd.isna(jh_row["first_not_ok_below"]) and pd.isna(jh_row["first_not_ok_above"])
    assert (jh_row["ok_from"], jh_row["ok_to"]) == (0.0, 0.3)
    assert not jh_row["boundary_found"]

    text = write_report(out, recording=False).read_text()
    findings = text.split("## Findings")[1].split("## Outcomes")[0]
    assert (
        "The 1-mode MPC stays stable for EI error from -40 % to +20 % (J_h error = 0 % "
        "(nominal)); first not ok: unstable at -60 % (below), unstable at +40 % (above)."
    ) in findings
    rows = pd.read_csv(out / "stability.csv")
    assert rows.loc[0, "ok_from"] == -0.4 and rows.loc[0, "first_not_ok_above"] == 0.4


def test_stability_when_the_nominal_case_is_unstable(tmp_path):
    spec = _spec("bad_nominal", grid={EI: [-0.2, 0.2]})
    out = fabricated_folder(spec, tmp_path, _known_metrics, lambda v: "ok" if v else "unstable")
    (row,) = _boundaries(out)
    assert "nominal value 0 % is itself unstable" in row["text"]
    assert pd.isna(row["ok_from"])


# ---------------------------------------------------------------------------- categories
def test_integer_and_string_values_are_categories(tmp_path):
    spec = _spec(
        "modes_coupling",
        grid={"predictor.n_modes": [1, 2, 3, 4], "predictor.coupling": ["exact", "paper"]},
    )

    def metrics(v: dict[str, Any]) -> dict[str, Any]:
        paper = v.get("predictor.coupling") == "paper"
        n = v.get("predictor.n_modes", 1)
        return full_metrics(
            residual_vibration_m=1e-3 * (3.0 if paper else 1.0) * (1 + 0.01 * n),
            settling_time_s=1.0 + 0.1 * (n - 1),
        )

    def status(v: dict[str, Any]) -> str:
        paper = v.get("predictor.coupling") == "paper"
        return "unstable" if paper and v.get("predictor.n_modes") == 4 else "ok"

    out = fabricated_folder(spec, tmp_path / "mc", metrics, status)
    table, study, params = _analyse(out)
    by_key = {p.key: p for p in params}
    assert by_key["predictor.n_modes"].kind == "ordinal"
    assert by_key["predictor.n_modes"].values == (1, 2, 3, 4)
    assert by_key["predictor.coupling"].kind == "categorical"
    assert by_key["predictor.coupling"].values == ("exact", "paper")
    ranking = rank_parameters(table, study, params)
    rv = ranking[ranking.metric == "residual_vibration_m"].iloc[0]
    assert rv.key == "predictor.coupling"
    assert rv.worst_degradation_percent == pytest.approx(200.0)
    st = ranking[ranking.metric == "settling_time_s"].iloc[0]
    assert st.key == "predictor.n_modes"
    assert st.worst_degradation_percent == pytest.approx(30.0)
    assert st.worst_at == "4"
    report = write_report(out, recording=False)
    for link in _figure_links(report):
        assert (out / link).is_file()
    assert "figures/heatmap_residual_vibration_m.png" in _figure_links(report)


# ---------------------------------------------------------------------------- degenerate
def test_all_failed_study(tmp_path):
    out = fabricated_folder(_ei_jh_grid(), tmp_path, lambda v: None, lambda v: "failed")
    report = write_report(out, recording=True)
    text = report.read_text()
    n = len(load_results(out))
    assert f"ok: 0, unstable: 0, failed: {n}" in text
    assert "failed: fabricated" in text, "the failure reason is listed"
    assert not (out / "summary.rrd").exists()
    assert "no case to draw" in text
    assert _figure_links(report) == []
    rows = pd.read_csv(out / "cases.csv")
    assert len(rows) == n and (rows.status == "failed").all()
    assert rows.settling_time_s.isna().all()


def test_single_case_study(tmp_path):
    out = fabricated_folder(_spec("single"), tmp_path, _known_metrics)
    text = write_report(out, recording=False).read_text()
    assert "Nothing varied" in text
    assert "ok: 1, unstable: 0, failed: 0" in text
    assert len(pd.read_csv(out / "ranking.csv")) == 0
    assert len(pd.read_csv(out / "cases.csv")) == 1


def test_no_results_at_all(tmp_path):
    spec = _ei_jh_grid()
    out = fabricated_folder(spec, tmp_path, _known_metrics)
    for path in (out / "cases").glob("*.json"):
        path.unlink()
    text = write_report(out, recording=True).read_text()
    assert "No case has a result" in text
    assert f"{len({c.case_id for c in spec.cases()})} case(s) of the study have no result" in text


def test_nan_metrics_are_written_and_marked(tmp_path):
    def metrics(v: dict[str, Any]) -> dict[str, Any]:
        m = _known_metrics(v)
        if v.get(EI) == 0.2:
            m["settling_time_s"] = math.nan
            m["rise_time_s"] = math.nan
        return m

    out = fabricated_folder(_spec("nan", grid={EI: [-0.2, 0.2]}), tmp_path, metrics)
    text = write_report(out, recording=False).read_text()
    assert "NaN" in text.split("## Cases")[1]
    assert "1 ok case(s) never settled" in text
    assert math.isnan(pd.read_csv(out / "cases.csv").settling_time_s.iloc[-1])


def test_a_study_of_before_the_saved_trajectories(real_study, tmp_path):
    """Resuming with results of the earlier layout: the report reads them as they are (no
    trajectories: the summary runs are missing, and it says how to regenerate them)."""
    out = tmp_path / "old"
    spec = _spec(
        "old", controller=ROBUST_GIVEN, grid={SENSOR: [-0.9, 0.0, 1.0], KU: [0.0, 9.0]}
    )
    run_folder(spec, out, old_format=True)
    text = write_report(out, recording=True).read_text()
    # (with the robust tuning the best case is not the nominal one here)
    for role in ("best", "nominal", "worst"):
        assert f"no trajectory was saved with the {role} case" in text
    assert not (out / "summary.rrd").exists()
    assert "regenerates them" not in text, "nothing is missing that the results name"
    new = (real_study / "report.md").read_text()
    for section in ("## Findings", "## Ranking: which mismatch costs most"):
        part = lambda t, s=section: t.split(s)[1].split("\n## ")[0]  # noqa: E731
        assert part(text) == part(new), f"{section} differs between the two layouts"


def test_the_setup_lists_the_design_and_the_truths_changes_as_a_table(real_study, tmp_path):
    """Issue 20 item 7: the report showed the truth as a JSON blob of differences and left
    out the tuning and the weights the MPC ran with."""
    text = (real_study / "report.md").read_text()
    # Issue 21: the line gives the design as built (the derived p and why, the terminal
    # weight used), not the tuning's table values.
    assert (
        "- Controller: MPC, Ts = 0.01 s, p = derived, m = 5; tuning 'robust': output weights "
        "[1, 1], move weights [0.3, 0.55], terminal weight 0; p = 70 (hub lag 3 J / B: hub "
        "settling 0.631 s); vibration: measured\n"
    ) in text
    spec = _spec(
        "changed_truth",
        truth={"tip_mass": 0.02, "hub": {"inertia": 0.2}},
        controller={"move_weights": [0.5, 0.5]},
    )
    out = run_folder(spec, tmp_path / spec.name)
    write_report(out, recording=False)
    text = (out / "report.md").read_text()
    assert "with 2 change(s) from the paper's rig (below)" in text and "{" not in text.split(
        "## What varied"
    )[0]
    assert "| hub inertia J_h (`truth.hub.inertia`) | kg m^2 | 0.14 | 0.2 |" in text
    assert "| tip mass (`truth.tip_mass`) | kg | 0 | 0.02 |" in text
    assert "tuning 'balanced' (the default): output weights [1, 1], move weights [0.5, 0.5], "\
        "terminal weight" in text
