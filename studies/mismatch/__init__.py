"""Model-mismatch studies: study files, the case function, the sweep runner, the report."""

from studies.mismatch.case import DEFAULT_CASE, PARAMETER_ERRORS, build_case, case_id, run_case
from studies.mismatch.runner import load_results, run_case_safely, run_study
from studies.mismatch.spec import Case, StudySpec, load_study, study_from_dict

__all__ = [
    "DEFAULT_CASE",
    "PARAMETER_ERRORS",
    "Case",
    "StudySpec",
    "build_case",
    "case_id",
    "load_results",
    "load_study",
    "run_case",
    "run_case_safely",
    "run_study",
    "study_from_dict",
]
