"""Report: ``results/tables.md`` and ``paper_figures/*.png``, from artifacts only.

Numbers in our columns come only from pipeline artifacts (index, HDF5 files, later
evaluation JSONs); the paper's numbers appear only in columns labelled as the paper's
(``onis/report/paper.py``).
"""

from onis.report.tables import write_report

__all__ = ["write_report"]
