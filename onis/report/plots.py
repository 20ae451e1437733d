"""The data behind the figures, as DVC plots (``dvc plots show`` / ``dvc plots diff``): one CSV
per model or evaluation artifact, named after it, written by ``onis report`` from the
artifacts only.  ``plot_files`` is the one naming rule: the report writes these files and
:mod:`onis.pipeline` declares them (report outputs, git-tracked) and their top-level ``plots:``
in dvc.yaml, so ``dvc plots show`` overlays one line per model in each plot.

    results/plots/training/<checkpoint stem>.csv    step, bc_loss   (the action loss per update)
    results/plots/validation/<checkpoint stem>.csv  step, score     (closed-loop validation score)
    results/plots/oneshot/<eval stem>.csv           level_index, level, K1, K2, ...  (success, %)

``level_index``: 0 = stationary ... 3 = high (``onis.constants.LEVELS``); a level an artifact
does not hold is left out.  A model without validation (selection off) has the header only.
"""
from __future__ import annotations

import csv
import io
import json
import os
from typing import Iterable, Sequence

from onis.constants import LEVELS

PLOTS_DIR = "results/plots"
TRAINING, VALIDATION, ONESHOT = "training", "validation", "oneshot"
MAX_POINTS = 500
# .dvc/plots/onis_lines.json: one colour per model (file), one dash per revision (DVC's own
# `linear` colours by revision only, so the models of one revision differ only by dash)
TEMPLATE = "onis_lines"
# plot id -> (kind, x, y, title, x label, y label) of the top-level dvc.yaml plots
DEFINITIONS = {
    "training_loss": (TRAINING, "step", "bc_loss", "Action (BC) loss", "update step", "action loss"),
    "validation_score": (VALIDATION, "step", "score", "Closed-loop validation score (train tasks)",
                         "update step", "validation score"),
    "oneshot_K1": (ONESHOT, "level_index", "K1", "One-shot success at K = 1 (0 stationary ... 3 high)",
                   "non-stationarity level", "success (%)"),
}


def _stem(path: str) -> str:
    return os.path.splitext(os.path.basename(path))[0]


def plot_files(kind: str, sources: Iterable[str], root: str = PLOTS_DIR) -> list[str]:
    """The CSV of each source artifact (a checkpoint for training/validation, an eval JSON for oneshot)."""
    return [f"{root}/{kind}/{_stem(s)}.csv" for s in sources]


def dvc_plots(training: Sequence[str], oneshot: Sequence[str], figures: Sequence[str] = ()) -> list[dict]:
    """The top-level ``plots:`` of dvc.yaml: one plot per definition over every source's CSV,
    then the report's figures as image plots."""
    files = {TRAINING: plot_files(TRAINING, training), VALIDATION: plot_files(VALIDATION, training),
             ONESHOT: plot_files(ONESHOT, oneshot)}
    out = [{pid: {"x": x, "y": {f: y for f in files[kind]}, "title": title, "x_label": xl, "y_label": yl,
                  "template": TEMPLATE}}
           for pid, (kind, x, y, title, xl, yl) in DEFINITIONS.items()]
    return out + list(figures)


def _csv(rows: list[dict], header: Sequence[str]) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(header), lineterminator="\n")
    w.writeheader()
    w.writerows(rows)
    return buf.getvalue()


def _thin(step: list, vals: list) -> list[tuple]:
    k = max(1, -(-len(step) // MAX_POINTS))
    pts = list(zip(step, vals))[::k]
    if step and pts[-1][0] != step[-1]:
        pts.append((step[-1], vals[-1]))      # the last update is always shown
    return pts


def training_rows(run: dict) -> tuple[list[dict], list[dict]]:
    """(training, validation) rows of one ``onis.report.training.read_curves`` record."""
    train = [{"step": int(s), "bc_loss": f"{float(v):.6g}"} for s, v in _thin(run["bc_step"], run["bc"])]
    val = [{"step": int(s), "score": f"{float(v):.4f}"} for s, v in zip(run["val_step"], run["val_score"])]
    return train, val


def oneshot_rows(result: dict) -> tuple[list[dict], list[str]]:
    """Rows (one per level) and header of one evaluation artifact's summary."""
    cells = {(int(r["K"]), r["level"]): r["score"] for r in result["summary"] if r.get("score") is not None}
    Ks = sorted({k for k, _ in cells})
    rows = []
    for i, lv in enumerate(LEVELS):
        if any((k, lv) in cells for k in Ks):
            rows.append({"level_index": i, "level": lv,
                         **{f"K{k}": (f"{100 * cells[k, lv]:.2f}" if (k, lv) in cells else "") for k in Ks}})
    return rows, ["level_index", "level", *[f"K{k}" for k in Ks]]


def write_plots(training_runs: Sequence[dict], training_paths: Sequence[str], oneshot_paths: Sequence[str],
                root: str = PLOTS_DIR) -> list[str]:
    """Write every plot CSV (atomically); returns the paths written.  ``training_runs`` are the
    read curves of ``training_paths`` (same order; a missing checkpoint is skipped)."""
    from onis.utils.io import atomic_write_text

    written = []
    runs = {r["path"]: r for r in training_runs}
    for src, ft, fv in zip(training_paths, plot_files(TRAINING, training_paths, root),
                           plot_files(VALIDATION, training_paths, root)):
        if src not in runs:
            continue
        train, val = training_rows(runs[src])
        for path, rows, header in ((ft, train, ("step", "bc_loss")), (fv, val, ("step", "score"))):
            os.makedirs(os.path.dirname(path), exist_ok=True)
            atomic_write_text(path, _csv(rows, header))
            written.append(path)
    for src, path in zip(oneshot_paths, plot_files(ONESHOT, oneshot_paths, root)):
        if not os.path.exists(src):
            continue
        with open(src) as f:
            rows, header = oneshot_rows(json.load(f))
        os.makedirs(os.path.dirname(path), exist_ok=True)
        atomic_write_text(path, _csv(rows, header))
        written.append(path)
    return written
