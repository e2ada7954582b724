"""The model version (studies.version) is bumped when simulated numbers change.

Stored case results are reused while their model version is the current one, so a change
to the models, the controllers or the loop that moves any simulated number must bump
``MODEL_VERSION``. This test holds reference numbers of three short runs (the paper's MPC
on the reduced process and on the FEM truth, the PI on the FEM) for the current version:
when they move, it fails and says to bump the version and record the new numbers here. It
is a regression guard on purpose, not a check of correctness (the physics is checked
against closed forms and independent models elsewhere).

Tolerance: 1e-9 relative. The runs are deterministic on a machine (ProxSuite's SSE2 build,
the FEM's fixed steps; the shipped studies reproduce bit for bit), and across the FEM's two
Exudyn modules they agree to 1e-12; any model change seen so far moved them by 1e-6 or more.
"""

from __future__ import annotations

import pytest

from studies.mismatch import MODEL_VERSION, run_case

#: Model version -> case id -> metric values of that version's models.
REFERENCE = {
    1: {
        "52a4a1e933b1": {  # the paper's MPC on the 4-mode reduced process, 2 s
            "peak_tip_deflection_m": 0.0647199882483794,
            "rms_tip_deflection_m": 0.019103153998493227,
            "effort_v_m_V2s": 384.6180048222556,
            "effort_v_p_V2s": 52463.715542842874,
            "steady_state_error_rad": -0.014258782753991506,
        },
        "62b435840f78": {  # the paper's MPC on the FEM truth, 1 s
            "peak_tip_deflection_m": 0.06492684781904623,
            "rms_tip_deflection_m": 0.026666744135565516,
            "effort_v_m_V2s": 383.06555679898,
            "effort_v_p_V2s": 38003.74615573302,
            "steady_state_error_rad": -0.5551464759418636,
        },
        "54ce95fcca64": {  # the PI on the FEM truth, 1 s
            "peak_tip_deflection_m": 0.12250733131874053,
            "rms_tip_deflection_m": 0.06066305111622416,
            "effort_v_m_V2s": 531.5887294895576,
            "steady_state_error_rad": -0.41410110089118324,
        },
    },
    2: {  # the FEM's solver settings of issue 24; the reduced process unchanged
        "52a4a1e933b1": {
            "peak_tip_deflection_m": 0.0647199882483794,
            "rms_tip_deflection_m": 0.019103153998493227,
            "effort_v_m_V2s": 384.6180048222556,
            "effort_v_p_V2s": 52463.715542842874,
            "steady_state_error_rad": -0.014258782753991506,
        },
        "62b435840f78": {
            "peak_tip_deflection_m": 0.06491593237757057,
            "rms_tip_deflection_m": 0.02666543573648694,
            "effort_v_m_V2s": 382.79442348972395,
            "effort_v_p_V2s": 38003.931594968875,
            "steady_state_error_rad": -0.5551068602831961,
        },
        "54ce95fcca64": {
            "peak_tip_deflection_m": 0.1225024795906397,
            "rms_tip_deflection_m": 0.060660487398206765,
            "effort_v_m_V2s": 531.509089744425,
            "steady_state_error_rad": -0.41407098842483403,
        },
    },
}
#: Version 3 (issue 21's design procedure, the FEM's slew-ramp boundaries) left these
#: three runs as they were: the paper's rig keeps its design bit for bit (p = 70, factor
#: 1) and they have ideal amplifiers.
REFERENCE[3] = REFERENCE[2]
RUNS = {
    "52a4a1e933b1": {"plant": "reduced", "manoeuvre": {"duration": 2.0}},
    "62b435840f78": {"manoeuvre": {"duration": 1.0}},
    "54ce95fcca64": {"controller": {"kind": "pi"}, "manoeuvre": {"duration": 1.0}},
}


@pytest.mark.parametrize("case", sorted(RUNS))
def test_the_reference_runs_are_those_of_the_model_version(case) -> None:
    assert MODEL_VERSION in REFERENCE, (
        f"MODEL_VERSION = {MODEL_VERSION} has no reference numbers: record them here"
    )
    result = run_case(RUNS[case])
    assert result["case_id"] == case
    for name, value in REFERENCE[MODEL_VERSION][case].items():
        assert result["metrics"][name] == pytest.approx(value, rel=1e-9), (
            f"{name} of case {case} moved from the numbers of model version {MODEL_VERSION}: "
            "if the change is meant, bump studies.version.MODEL_VERSION (stored study "
            "results are then simulated again) and record the new numbers in this test"
        )
