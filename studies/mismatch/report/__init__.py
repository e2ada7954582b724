"""The report of a mismatch study: tables, CSV, figures, ranking, stability boundary, summary.

:func:`write_report` turns a study's results into ``report.md`` in the study's results
folder, with everything it refers to beside it::

    results/<study>/report.md        the report (relative links to everything below)
    results/<study>/cases.csv        every case: its varied values, status, all metrics
    results/<study>/ranking.csv      which mismatch degrades each ranked metric most
    results/<study>/stability.csv    the stability boundary along each varied parameter
    results/<study>/figures/*.png    sensitivity plots, heat maps, best/nominal/worst runs
    results/<study>/summary.rrd      Rerun recording: best, nominal and worst runs

Status, used throughout: ``ok`` (completed and not diverging), ``unstable`` (a divergence
criterion of :mod:`studies.mismatch.case` held) or ``failed`` (the plant or controller
raised). Failed cases say nothing about control performance; they are counted and listed,
and left out of rankings and boundaries except as the end of a stable interval.

The modules, each with the definitions it implements (also stated in the report's text):

* :mod:`.parameters`: the varied parameters, their kinds and *nominal values*;
* :mod:`.rows`: the cases as the report reads them, and the *nominal slice* of a
  parameter (or the closest grid values to nominal);
* :mod:`.ranking`: the *ranking*, one at a time (grids) or by Spearman's rank correlation
  (Monte Carlo);
* :mod:`.stability`: the *stability boundary* along each parameter;
* :mod:`.tables`: ``cases.csv``, ``ranking.csv``, ``stability.csv`` and the markdown
  tables;
* :mod:`.figures`: sensitivity plots, heat maps, the summary runs' time histories;
* :mod:`.findings`: the generated findings paragraph;
* :mod:`.summary_runs`: the *best* and *worst* cases and the re-runs for ``summary.rrd``;
* :mod:`.document`: :func:`write_report`, which assembles ``report.md``.
"""

from studies.mismatch.report.document import write_report
from studies.mismatch.report.parameters import Parameter, study_parameters
from studies.mismatch.report.ranking import RANKED_METRICS, rank_parameters
from studies.mismatch.report.stability import stability_boundaries

__all__ = [
    "RANKED_METRICS",
    "Parameter",
    "rank_parameters",
    "stability_boundaries",
    "study_parameters",
    "write_report",
]
