"""``tbl: long_horizon`` of ``results/tables.md`` and ``metrics.json``'s ``ablations.long_horizon``:
S-OnIS on the 10-object scene (the variant ``long_horizon`` of :mod:`onis.variants`: its own data,
domain CLIP, skills and skill transfer), from language instructions and from video
demonstrations, one column per K = 1..10, and the ceiling row (ours): the chain's pi_tr given the
true subtask's skill at every step (its ``evaluate_ceiling_s_onis``).  A cell is Tables 1/2's: the
mean score (subtasks completed in order / K) of the episodes with that K, with the interval by
episode (:func:`onis.utils.stats.mean_interval`), beside the paper's number.  Below it, where the episodes
fail, per subtask (:func:`onis.report.ceiling.failures`).  The scene is not the main run's, so
nothing is paired with the main model.
"""
from __future__ import annotations

import json
import os
from typing import Sequence

from onis.constants import CEILING_MODALITY, SCENE_SUBTASKS
from onis.report.ablations import cell_metric, cell_text, score_cell, variant_of
from onis.report.ceiling import failure_cell, failures
from onis.report.paper import PAPER_LONG_HORIZON

TABLE = "long_horizon"
ROW_NAMES = {"language": "OnIS (Language Instruction)", "video": "OnIS (Video Demonstration)",
             CEILING_MODALITY: "pi_tr with the true skills (the ceiling, ours)"}


def row_key(modality: str, K: int) -> str:
    """A cell's key in ``metrics.json`` (``ablations.long_horizon.cells``): ``"language | K = 3"``."""
    return f"{modality} | K = {K}"


def collect(ablation_paths: Sequence[str], variants) -> dict:
    """{variant name: {modality: {K: [score]}}} of the variants of the table with results, and under
    ``"episodes"`` each modality's episode records (the failure breakdown)."""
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
        out[name].setdefault("episodes", {})[r["modality"]] = r["episodes"]
    return out


def write_long_horizon(ablation_paths: Sequence[str], variants, profile: str | None = None) -> tuple[str, dict]:
    """(markdown, {variant: metrics}); empty without results.  ``profile``: the run's (its sizes are named)."""
    runs = collect(ablation_paths, variants)
    if not runs:
        return "", {}
    text, metrics = [], {}
    for v in (v.for_profile(profile) for v in variants if v.name in runs):
        run = runs[v.name]
        episodes = run.pop("episodes", {})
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
        for mod in ROW_NAMES:   # the paper's row order: language, then video; then the ceiling
            if mod == CEILING_MODALITY and mod not in run:
                continue
            by_k = run.get(mod, {})
            cells = {k: score_cell(by_k.get(k, [])) for k in ks}
            paper = PAPER_LONG_HORIZON.get(mod, {})
            lines.append(f"| {ROW_NAMES[mod]} | " + " | ".join(
                cell_text(cells[k], paper.get(k), show_paper=mod in PAPER_LONG_HORIZON) for k in ks) + " |")
            entry["cells"].update({row_key(mod, k): cell_metric(cells[k]) for k in ks if cells[k] is not None})
        subtasks = SCENE_SUBTASKS["long_horizon"]
        fails = {mod: failures(episodes[mod], subtasks) for mod in ROW_NAMES if mod in episodes}
        if fails:
            lines += ["", "Where the episodes fail: per subtask, of the episodes that reached it (every earlier "
                      "subtask of the task done), the % that stopped there, with the counts stopped / reached; "
                      "every K pooled.", "", "| run | " + " | ".join(subtasks) + " |",
                      "|---|" + "---:|" * len(subtasks)]
            lines += [f"| {ROW_NAMES[mod]} | " + " | ".join(failure_cell(f, s) for s in subtasks) + " |"
                      for mod, f in fails.items()]
            entry["failures"] = {mod: {s: {"reached": f[s][0], "stopped": f[s][1]} for s in f}
                                 for mod, f in fails.items()}
        text.append("\n".join(lines) + "\n")
        metrics[v.name] = entry
    return "\n".join(text), metrics
