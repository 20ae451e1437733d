"""``tbl: long_horizon`` of ``results/tables.md`` and ``metrics.json``'s ``ablations.long_horizon``:
S-OnIS on the 10-object scene (the variant ``long_horizon`` of :mod:`onis.variants`: its own data,
domain CLIP, skills and skill transfer), from language instructions and from video
demonstrations, one column per K = 1..10.  A cell is Tables 1/2's: the mean score (subtasks
completed in order / K) of the episodes with that K, with the Wilson interval
(:func:`onis.evaluate.harness.mean_ci`), beside the paper's number.  The scene is not the main
run's, so nothing is paired with the main model.
"""
from __future__ import annotations

import json
import os
from typing import Sequence

from onis.report.ablations import cell_metric, cell_text, score_cell, variant_of
from onis.report.paper import PAPER_LONG_HORIZON

TABLE = "long_horizon"
ROW_NAMES = {"language": "OnIS (Language Instruction)", "video": "OnIS (Video Demonstration)"}


def row_key(modality: str, K: int) -> str:
    """A cell's key in ``metrics.json`` (``ablations.long_horizon.cells``): ``"language | K = 3"``."""
    return f"{modality} | K = {K}"


def collect(ablation_paths: Sequence[str], variants) -> dict:
    """{variant name: {modality: {K: (scores, K)}}} of the variants of the table with results."""
    names = {v.name for v in variants if v.table == TABLE}
    out: dict = {}
    for p in ablation_paths:
        name = variant_of(p, variants)
        if name not in names or not os.path.exists(p):
            continue
        with open(p) as f:
            r = json.load(f)
        if r.get("specs", "oneshot") != "oneshot" or r.get("method") != "S-OnIS":
            continue
        by_k: dict = {}
        for e in r["episodes"]:
            by_k.setdefault(int(e["K"]), []).append(float(e["score"]))
        out.setdefault(name, {})[r["modality"]] = by_k
    return out


def write_long_horizon(ablation_paths: Sequence[str], variants, profile: str | None = None) -> tuple[str, dict]:
    """(markdown, {variant: metrics}); empty without results.  ``profile``: the run's (its sizes are named)."""
    runs = collect(ablation_paths, variants)
    if not runs:
        return "", {}
    text, metrics = [], {}
    for v in (v.for_profile(profile) for v in variants if v.name in runs):
        run = runs[v.name]
        ks = sorted({k for by_k in run.values() for k in by_k} | set(PAPER_LONG_HORIZON["language"]))
        lines = [f"### `tbl: long_horizon` ({v.label}; variant `{v.name}`)", "",
                 "S-OnIS on the long-horizon scene (`onis.envs.long_horizon`: 10 objects; tasks = the first K "
                 "subtasks of 24 fixed orders of its 10 subtasks, 16 train / 8 eval, `onis.constants.TASK_SETS`), "
                 "its own chain in the DAG: data, domain CLIP, S-OnIS, labels, Phi_dec, psi_enc / pi_tr trained on "
                 "that scene (the variant's overrides: " + ", ".join(f"`{s}`" for s in v.sets if not s.startswith("env.subtasks="))
                 + ", and its 10 subtasks as `env.subtasks`). The eval "
                 "orders' first two subtasks begin no train order, so every K >= 2 task is unseen. Cells: "
                 "**ours [95% interval] (paper)**, subtasks completed in order / K; \"–\": not run in this profile.",
                 "", "| | " + " | ".join(f"K = {k}" for k in ks) + " |", "|---|" + "---:|" * len(ks)]
        entry: dict = {"table": TABLE, "label": v.label, "cells": {}}
        for mod in ROW_NAMES:   # the paper's row order: language, then video
            by_k = run.get(mod, {})
            cells = {k: score_cell(by_k.get(k, []), k) for k in ks}
            lines.append(f"| {ROW_NAMES[mod]} | " + " | ".join(
                cell_text(cells[k], PAPER_LONG_HORIZON[mod].get(k)) for k in ks) + " |")
            entry["cells"].update({row_key(mod, k): cell_metric(cells[k]) for k in ks if cells[k] is not None})
        text.append("\n".join(lines) + "\n")
        metrics[v.name] = entry
    return "\n".join(text), metrics
