"""``predictor.source`` (issue 23): the MPC designed on the data sheet, on the rig
identified from tests on the truth, or on the exact truth; and the report's comparison."""

from __future__ import annotations

import math

import pytest

from fem_plant.rig import TYPICAL_AMPLIFIER_DYNAMICS, RigSpec
from mpc.errors import InputError
from studies.run import RunSpec

TRUTH = {"beam": {"youngs_modulus": 0.8 * 6.9e10}, "damping_ratio": 0.03, "hub": {"inertia": 0.196}}


@pytest.fixture(scope="module")
def sheet() -> RigSpec:
    return RigSpec.paper().replace(
        amplifier=dict(TYPICAL_AMPLIFIER_DYNAMICS), sensor={"input_resistance": 1e6}
    )


def _run(sheet: RigSpec, source: str, **predictor) -> RunSpec:
    return RunSpec.from_dict(
        {"plant": "reduced", "truth": TRUTH, "predictor": {"source": source, **predictor}},
        rig=sheet,
    )


def test_the_data_sheet_design_reads_the_study_rig(sheet) -> None:
    run = _run(sheet, "datasheet", errors={"hub_inertia": 0.1})
    assert run.predictor.datasheet == sheet
    # The data sheet's values, not the truth's; its own errors on top.
    assert run.predictor_rig.beam.youngs_modulus == sheet.beam.youngs_modulus
    assert run.predictor_rig.hub.inertia == pytest.approx(0.14 * 1.1, rel=1e-12)
    assert run.truth.hub.inertia == 0.196
    # The source and the data sheet are in the identity; the default design keeps its id.
    exact = _run(sheet, "truth")
    plain = RunSpec.from_dict({"plant": "reduced", "truth": TRUTH}, rig=sheet)
    assert exact.run_id() == plain.run_id() != run.run_id()
    assert exact.predictor.datasheet is None
    # A varied key through with_changes finds the run's own rig as the data sheet.
    assert exact.with_changes({"predictor.source": "datasheet"}).predictor.datasheet == sheet
    # And the dict form round-trips (a case reloaded from its record).
    assert RunSpec.from_dict(run.to_dict()).predictor == run.predictor


def test_the_identified_design_fits_the_truth_from_the_data_sheet(sheet) -> None:
    """Reference: the truth's own values. The tests (5 s motor pulse, 5 s actuator step,
    the default noise) on the FEM truth, the fit from the data sheet: the bench's accuracy
    (docs/identification.md: J_h within 1.23 % over 20 draws, E within 0.24 %); tolerance
    2 % and 1 %, the issue's target for J_h."""
    run = _run(sheet, "identified", identification_seed=3)
    rig = run.predictor_rig  # identified now, on first use
    assert math.isclose(rig.hub.inertia, 0.196, rel_tol=0.02)
    assert math.isclose(rig.beam.youngs_modulus, 0.8 * 6.9e10, rel_tol=0.01)
    assert math.isclose(rig.damping_ratio, 0.03, rel_tol=0.10)
    assert run.run_id() != _run(sheet, "identified", identification_seed=4).run_id()


@pytest.mark.parametrize(
    ("predictor", "match"),
    [
        ({"source": "guess"}, r"predictor\.source: .*'guess'"),
        ({"source": "identified", "errors": {"hub_inertia": 0.1}}, "no assumed errors"),
        ({"source": "identified", "identification_seed": -1}, "identification_seed"),
        ({"source": "datasheet", "datasheet": "a.toml"}, r"predictor\.datasheet: must be a rig"),
    ],
)
def test_bad_design_sources_are_named(sheet, predictor, match) -> None:
    with pytest.raises(InputError, match=match):
        RunSpec.from_dict({"plant": "reduced", "predictor": predictor}, rig=sheet)


def test_the_report_puts_each_design_beside_the_exact_one(tmp_path) -> None:
    import pandas as pd

    from studies.mismatch.report.designs import design_comparison
    from studies.mismatch.report.parameters import Parameter

    source = Parameter("predictor.source", "design", "", "categorical",
                       ("datasheet", "truth"), "truth", False, False)  # fmt: skip
    table = pd.DataFrame(
        {
            "predictor.source": ["truth", "datasheet", "truth"],
            "truth.beam.youngs_modulus": [5e10, 5e10, 6.9e10],
            "status": ["ok", "ok", "ok"],
            "settling_time_s": [2.0, 1.5, 1.2],
        }
    )
    modulus = Parameter("truth.beam.youngs_modulus", "E", "Pa", "continuous",
                        (5e10, 6.9e10), 6.9e10, False, False)  # fmt: skip
    lines = design_comparison(table, [source, modulus], ["settling_time_s"])
    text = "\n".join(lines)
    assert "1.5 (-25.0 %)" in text  # 1.5 s against the exact design's 2.0 s
    assert "at most settling time 25.0 % from the exact design" in text
    assert "6.9e+10" not in text  # the exact design alone is not a comparison
    assert design_comparison(table, [modulus], ["settling_time_s"]) == []


def test_the_shipped_data_sheet_holds_the_typical_electronics() -> None:
    """studies/configs/rigs/paper_datasheet.toml writes out TYPICAL_AMPLIFIER_DYNAMICS (a
    rig file cannot name the constant): the two must not drift apart."""
    from pathlib import Path

    import studies

    path = Path(studies.__file__).parent / "configs" / "rigs" / "paper_datasheet.toml"
    expected = RigSpec.paper().replace(
        amplifier=dict(TYPICAL_AMPLIFIER_DYNAMICS), sensor={"input_resistance": 1e6}
    )
    assert RigSpec.from_toml(path) == expected
