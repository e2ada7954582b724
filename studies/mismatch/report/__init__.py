"""The report of a mismatch study, a function of its results table and saved trajectories.

:func:`write_report` reads a study's results folder (the table of
:func:`studies.mismatch.load_results`, ``study.json`` and the trajectories the runner saved)
and writes, beside them::

    <out>/report.md          the report (relative links to everything below)
    <out>/results.parquet    the results table (studies.mismatch.write_tables)
    <out>/cases.csv          the same table as CSV
    <out>/ranking.csv        which mismatch degrades each ranked metric most
    <out>/stability.csv      the stability boundary along each varied parameter
    <out>/figures/*.png      sensitivity plots, heat maps, best/nominal/worst runs
    <out>/summary.rrd        Rerun recording: best, nominal and worst runs

It never runs a case. The modules: :mod:`.parameters` (the varied parameters, their kinds
and nominal values), :mod:`.analysis` (slices, ranking, stability boundary, best and
worst: the methods are stated in its ``METHODS``), :mod:`.findings` (the generated
paragraph), :mod:`.figures`, :mod:`.summary` (the saved trajectories of the best, nominal
and worst cases), :mod:`.text` (names, units, number formats, Markdown) and
:mod:`.document` (``report.md``).
"""

from studies.mismatch.report.analysis import (
    best_and_worst,
    case_slice,
    rank_parameters,
    ranked_metrics,
    stability_boundaries,
)
from studies.mismatch.report.document import write_report
from studies.mismatch.report.parameters import Parameter, fill_defaults, study_parameters

__all__ = [
    "Parameter",
    "best_and_worst",
    "case_slice",
    "fill_defaults",
    "rank_parameters",
    "ranked_metrics",
    "stability_boundaries",
    "study_parameters",
    "write_report",
]
