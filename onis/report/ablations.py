"""The ablations part of ``results/tables.md`` and ``metrics.json``'s ``ablations``:
every ablation variant of :data:`onis.variants.VARIANTS` (group ``ablations``) as a column of
its paper table, beside the main model's column, from the evaluation artifacts only.

A variant's results lie under its root (``results/variants/<name>/eval/*.json``); the main
model's are the main run's (``results/eval/onis_s_onis_language.json`` and
``unseen_s_onis_language.json``).  Both ran the same seeded episodes, so each difference is
paired episode by episode (matched on task, K, level, episode index and seed).

* ``table:temporal_contrastive``: two rows, "Unseen Stationary" (the episodes of
  ``table:language_stationary``: seen tasks, m ~ U(evaluation.unseen_m), b = 0) and
  "Non-Stationary" (the Table 2 episodes of the levels low, medium and high); each row pools
  every K of ``evaluation.K`` with equal weight (the same number of episodes per K).
* ``tbl: ablation_contrastive``: one row per (K, level) of Table 2, plus "OnIS wo/h".
* Paired differences: variant minus main, per-episode score (subtasks completed in order / K),
  mean over the table's episodes with the paired bootstrap interval over those episodes
  (:func:`onis.utils.stats.paired_interval`).  The paper's direction is the
  sign of the same difference in the paper's table (its variant column minus the column of our main
  model, averaged over the rows both have; "below" where the paper has no numbers, e.g. OnIS wo/h):
  our main model is the paper's "w/ Contra, wo/ VQ" column (``dynamics_encoder.vq: false``), so the
  paper's own model ("w/ Contra, w/ VQ") is expected above it.  "holds": the interval lies on the
  paper's side of 0; "reversed": on the other side; "unresolved": it contains 0.

Every cell, pooled (temporal contrast) or (K, level), has Tables 1/2's interval by episode
(:func:`onis.utils.stats.mean_interval`).
"""
from __future__ import annotations

import json
import math
import os
from typing import Sequence

import numpy as np

from onis.constants import LEVELS
from onis.report.paper import PAPER_ABLATION_CONTRASTIVE, PAPER_TEMPORAL_CONTRASTIVE
from onis.utils.stats import INTERVAL_METHOD, mean_interval, paired_interval

METHOD, MODALITY = "S-OnIS", "language"
NON_STATIONARY = ("low", "medium", "high")
ROWS_TEMPORAL = ("Unseen Stationary", "Non-Stationary")
# the tables of S-OnIS-language variants drawn here (the main model is one of their columns)
LANGUAGE_TABLES = ("temporal_contrastive", "ablation_contrastive")
_KEY = ("task_id", "K", "level", "episode", "seed")


def _load(path: str) -> dict:
    with open(path) as f:
        return json.load(f)


def variant_of(path: str, variants) -> str | None:
    """The ablation variant whose output root holds ``path`` (None: none)."""
    return next((v.name for v in variants if path.startswith(v.out_root + "/")), None)


def collect_runs(main_paths: Sequence[str], ablation_paths: Sequence[str], variants) -> dict:
    """{run: {specs: results JSON}} for the main model ("main": S-OnIS, language, from
    ``main_paths``) and every ablation variant with results."""
    runs: dict = {}
    for p in main_paths:
        r = _load(p)
        if r.get("method") == METHOD and r.get("modality") == MODALITY:
            runs.setdefault("main", {})[r.get("specs", "oneshot")] = r
    for p in ablation_paths:
        name = variant_of(p, variants)
        if name is None:
            raise ValueError(f"ablation results {p} lie under no ablation variant's root")
        r = _load(p)
        if r.get("kind") == "embedding_maps":        # onis.report.maps draws those
            continue
        if (r.get("method"), r.get("modality")) != (METHOD, MODALITY):   # e.g. with_vq's video run (Tables 1/2)
            continue
        runs.setdefault(name, {})[r.get("specs", "oneshot")] = r
    return runs


def _episodes(run: dict, specs: str, levels: Sequence[str]) -> dict:
    r = run.get(specs)
    if r is None:
        return {}
    return {tuple(e[k] for k in _KEY): float(e["score"]) for e in r["episodes"] if e["level"] in levels}


def _row_episodes(run: dict, table: str, row) -> dict:
    if table == "temporal_contrastive":
        return (_episodes(run, "unseen_stationary", ("stationary",)) if row == "Unseen Stationary"
                else _episodes(run, "oneshot", NON_STATIONARY))
    K, lv = row
    return {k: v for k, v in _episodes(run, "oneshot", (lv,)).items() if k[1] == K}


def _rows(table: str, runs: dict) -> list:
    if table == "temporal_contrastive":
        return list(ROWS_TEMPORAL)
    ks = sorted({int(row["K"]) for run in runs.values() for row in run.get("oneshot", {}).get("summary", [])}
                | {K for K, _ in PAPER_ABLATION_CONTRASTIVE})
    return [(K, lv) for K in ks for lv in LEVELS]


def score_cell(scores) -> dict | None:
    """Tables 1/2's cell of per-episode scores: {"score", "ci": [lo, hi], "episodes"} with the
    interval by episode (:func:`onis.utils.stats.mean_interval`); None without episodes."""
    if len(scores) == 0:
        return None
    m, lo, hi = mean_interval(np.asarray(scores, dtype=float))
    return {"score": m, "ci": [lo, hi], "episodes": len(scores)}


def cell(run: dict, table: str, row) -> dict | None:
    """{"score", "ci": [lo, hi], "episodes"} of one cell (fractions), or None without results."""
    eps = _row_episodes(run, table, row)
    if not eps:
        return None
    return score_cell(np.array(list(eps.values())))


def paper_expects(table: str, rows, label: str, main_label: str) -> str:
    """"below" or "above": the sign of (variant - main) in the paper's table, averaged over the rows
    where it has both columns; "below" without numbers (an ablation is expected to hurt)."""
    d = [p - q for row in rows for p, q in [(_paper(table, row, label), _paper(table, row, main_label))]
         if p is not None and q is not None]
    return "above" if d and float(np.mean(d)) > 0 else "below"


def paired_difference(run: dict, main: dict, table: str, rows, expects: str = "below") -> dict | None:
    """Variant minus main over the episodes both ran (every row of the table); ``expects``: the
    paper's direction (:func:`paper_expects`)."""
    x, y = [], []
    for row in rows:
        a, b = _row_episodes(run, table, row), _row_episodes(main, table, row)
        shared = sorted(a.keys() & b.keys(), key=str)
        x += [a[k] for k in shared]
        y += [b[k] for k in shared]
    if len(x) < 2:
        return None
    m, lo, hi = paired_interval(x, y)
    below, above = hi < 0, lo > 0
    if expects == "above":
        below, above = above, below
    verdict = "holds" if below else "reversed" if above else "unresolved"
    return {"mean": m, "ci": [lo, hi], "episodes": len(x), "paper_expects": expects, "paper_direction": verdict}


def cell_text(c: dict | None, paper: float | None = None, show_paper: bool = True) -> str:
    """``ours [interval] (paper)`` of a cell ``{"score", "ci": [lo, hi]}`` -- Tables 1/2's format
    (:func:`onis.report.oneshot._cell`)."""
    from onis.report.oneshot import _cell

    row = None if c is None else {"score": c["score"], "ci_low": c["ci"][0], "ci_high": c["ci"][1]}
    return _cell(row, paper, show_paper)


def _row_label(table: str, row) -> str:
    return row if table == "temporal_contrastive" else f"{row[0]} | {row[1]}"


def _paper(table: str, row, label: str) -> float | None:
    src = PAPER_TEMPORAL_CONTRASTIVE if table == "temporal_contrastive" else PAPER_ABLATION_CONTRASTIVE
    return src.get(row, {}).get(label)


def ablation_tables(runs: dict, variants, tables: dict) -> tuple[str, dict]:
    """(markdown, metrics) of every ablation table with at least one variant's results."""
    text, metrics = [], {}
    if "main" not in runs:
        return "", {}
    for table, main_label in tables.items():
        cols = [(main_label, "main")] + [(v.label, v.name) for v in variants
                                         if v.table == table and v.name in runs]
        if len(cols) == 1:
            continue
        rows = _rows(table, runs)
        head = "| " + ("Dynamics" if table == "temporal_contrastive" else "K | non-st.") + " | " + \
               " | ".join(c for c, _ in cols) + " |"
        lines = [f"### `{table}`", "", head,
                 "|---" * (1 if table == "temporal_contrastive" else 2) + "|" + "---:|" * len(cols)]
        for row in rows:
            cells = [cell_text(cell(runs[n], table, row), _paper(table, row, lab)) for lab, n in cols]
            lines.append(f"| {_row_label(table, row)} | " + " | ".join(cells) + " |")
        lines += ["", "| variant | vs the main model (percentage points) [95% interval] | episodes | "
                      "the paper's direction vs the main model | here |", "|---|---:|---:|---|---|"]
        for lab, n in cols[1:]:
            d = paired_difference(runs[n], runs["main"], table, rows, paper_expects(table, rows, lab, main_label))
            if d is not None:
                lines.append(f"| {lab} | {100 * d['mean']:+.1f} [{100 * d['ci'][0]:+.1f}, {100 * d['ci'][1]:+.1f}] | "
                             f"{d['episodes']} | {d['paper_expects']} | {d['paper_direction']} |")
            metrics[n] = {"table": table, "label": lab,
                          "cells": {_row_label(table, r): cell_metric(cell(runs[n], table, r)) for r in rows},
                          "paired_difference": None if d is None else
                          {"mean": round(100 * d["mean"], 2), "ci": [round(100 * x, 2) for x in d["ci"]],
                           "episodes": d["episodes"], "paper_expects": d["paper_expects"],
                           "paper_direction": d["paper_direction"]}}
        metrics.setdefault("main", {})[table] = {"label": main_label, "cells": {
            _row_label(table, r): cell_metric(cell(runs["main"], table, r)) for r in rows}}
        text.append("\n".join(lines) + "\n")
    if not text:
        return "", {}
    intro = ["## Ablations", "",
             "S-OnIS from language instructions; each column is one variant of `onis/variants.py` (a name plus "
             "params overrides, retrained from the stages its overrides reach), evaluated on the SAME seeded episodes "
             "as the main model, so each difference below a table is paired episode by episode. Cells: "
             "**ours [95% interval] (paper)**, per-episode score = subtasks completed in order / K. "
             "`temporal_contrastive` pools K = " + ", ".join(str(K) for K in _ks(runs)) + " with equal weight "
             "(\"Unseen Stationary\": the `table:language_stationary` episodes; \"Non-Stationary\": the Table 2 "
             "episodes of the levels low, medium and high). Every interval is by episode, as in Tables 1/2 ("
             + INTERVAL_METHOD + "). Differences: variant minus main, mean over the shared episodes.", ""]
    return "\n".join(intro) + "\n" + "\n".join(text), metrics


def _ks(runs: dict) -> list:
    return sorted({int(row["K"]) for run in runs.values() for r in run.values() for row in r.get("summary", [])})


def cell_metric(c: dict | None) -> dict | None:
    """A cell for metrics.json: percent, interval (None where undefined), episodes."""
    if c is None:
        return None
    ci = None if any(math.isnan(x) for x in c["ci"]) else [round(100 * x, 2) for x in c["ci"]]
    return {"percent": round(100 * c["score"], 2), "ci": ci, "episodes": c["episodes"]}


def write_ablations(main_paths: Sequence[str], ablation_paths: Sequence[str], variants, tables: dict) -> tuple[str, dict]:
    """``variants``: the ablation variants (``onis.variants.VARIANTS`` of group ``ablations``),
    ``tables``: paper table -> the main model's column label (``onis.variants.ABLATION_TABLES``);
    given by the caller (the CLI), since the report sits below the variant table's layer."""
    variants = [v for v in variants if v.group == "ablations"]
    # tables with their own layout (methods as columns) are drawn by onis.report.use_cases
    others = [v for v in variants if v.table not in LANGUAGE_TABLES]
    variants = [v for v in variants if v.table in LANGUAGE_TABLES]
    runs = collect_runs([p for p in main_paths if os.path.exists(p)],
                        [p for p in ablation_paths if os.path.exists(p) and variant_of(p, others) is None], variants)
    return ablation_tables(runs, variants, {t: c for t, c in tables.items() if t in LANGUAGE_TABLES})
