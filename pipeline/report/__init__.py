"""Report pages: one self-contained HTML page per trial and one per cohort.

- :func:`write_trial_report` (:mod:`pipeline.report.trial`): ``unloader report RESULTS.h5``
  and ``unloader run``'s ``<trial>.html``: summary, the paper's cases beside ours, inline
  figures, the embedded playback, warnings and provenance, all read from the results file;
- :func:`write_cohort_page` (:mod:`pipeline.report.cohort`): ``OUT/cohort.html`` at the end
  of a batch: a sortable row per trial, failures, mean ± SD curves, distributions, links.

Pages load nothing from the network: inline style, inline SVG figures, the playback in an
``<iframe srcdoc>`` with meshcat's viewer inlined.
"""

from pipeline.report.cohort import write_cohort_page
from pipeline.report.trial import write_trial_report

__all__ = ["write_cohort_page", "write_trial_report"]
