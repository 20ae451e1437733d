"""Report: ``results/tables.md`` and ``paper_figures/*.png``, from artifacts only.

Numbers in our columns come only from pipeline artifacts (index, HDF5 files, later
evaluation JSONs); the paper's numbers appear only in columns labelled as the paper's
(``onis/report/paper.py``).
"""

__all__ = ["write_report"]


def __getattr__(name):   # lazy: onis.pipeline imports onis.report.plots, and parsing the DAG needs no numpy
    if name == "write_report":
        from onis.report.tables import write_report

        return write_report
    raise AttributeError(name)
