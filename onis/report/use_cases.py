"""The use-case tables whose rows are variants and whose columns are methods,
from the evaluation artifacts only:

* ``noisyvisual`` (the paper's "Noisy video demonstration"): the video methods of Table 1 on
  the 4-stage tasks with the eval video demonstrations corrupted (color jitter, Gaussian
  noise, cutout; ``onis.clip.noise``); a cell pools every level of the K = 4 episodes.
* ``novellanguage`` ("Instruction variation"): U-OnIS and S-OnIS on Table 2's episodes with
  the eval instructions rephrased (verb replacement, modifier extension, verbose
  instructions; ``onis.data.instructions.REPHRASINGS``); a cell pools every K and level.
* ``prompt_sample_efficiency`` (fig:prompt_sample_efficiency): S-OnIS from video with its prompt
  trained on the first 4 / 8 / 16 annotated episodes; its columns are K (levels pooled).
* ``realworld_noisy_finetune`` (the paper's real-world videos; here a STAND-IN): S-OnIS from the
  eval video demonstrations re-rendered in a shifted visual domain at three noise levels, without
  and with the prompt fine-tuned on one annotated demonstration in that domain; two tables, the
  success rate and the skills matching ratio (``skill_match`` of the results; stationary episodes).

Rows: the main run's (clean / seen) results and one row per variant of
:data:`onis.variants.VARIANTS` naming the table (its label is the row).  Cells use the interval
by episode of Tables 1/2 (:func:`onis.utils.stats.mean_interval`).  Every variant ran the main
run's seeded episodes (same tasks, dynamics, seeds; only the demonstration differs), so "variant
minus clean" is paired episode by episode (:func:`onis.utils.stats.paired_interval`).
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from onis.report.ablations import _KEY, cell_metric, cell_text, score_cell, variant_of
from onis.report.paper import PAPER_NOISYVISUAL, PAPER_NOVELLANGUAGE, PAPER_REALWORLD, PAPER_REALWORLD_MATCH
from onis.utils.stats import paired_interval


@dataclass(frozen=True)
class UseCaseTable:
    """A table whose rows are variants (plus the clean main run) and whose columns are the
    methods (``by="method"``) or, for one method, each K (``by="K"``)."""
    name: str                       # the paper's label (a key of onis.variants.ABLATION_TABLES)
    title: str
    methods: tuple[str, ...]
    modality: str
    clean: str                      # the main run's row
    paper: dict                     # {row: {method: percent}}
    Ks: tuple[int, ...] | None      # the K whose episodes a cell pools (None: every K)
    intro: str
    by: str = "method"              # the columns: the methods, or (one method) each K of the results
    metric: str = "score"           # the episode field a cell averages (score: subtasks completed / K)
    levels: tuple[str, ...] | None = None   # the levels whose episodes a cell pools (None: every level)
    variants_of: str | None = None  # the variants' table key (onis.variants.ABLATION_TABLES; None: name)

    @property
    def table_key(self) -> str:
        return self.variants_of or self.name


NOISYVISUAL = UseCaseTable(
    "noisyvisual", "corrupted video demonstrations", ("V-SPiRL", "BC-Z", "U-OnIS", "S-OnIS"), "video", "No noise",
    PAPER_NOISYVISUAL, (4,),
    "The eval video demonstrations' frames corrupted before CLIP (`onis.clip.noise`, torchvision transforms v2; "
    "params `video_noise`), Table 1's K = 4 episodes (every level pooled). The paper's \"No noise\" number is its "
    "Table 1 K = 4 cells averaged over the levels.")
NOVELLANGUAGE = UseCaseTable(
    "novellanguage", "language instruction variations", ("U-OnIS", "S-OnIS"), "language", "Seen instruction",
    PAPER_NOVELLANGUAGE, None,
    "Table 2's episodes (every K and level pooled, each episode weighted by its K in the interval) with the eval "
    "instructions rephrased by the held-out variants of `onis.data.instructions` (the paper's "
    "`table:example_instruction_variation` verbatim for the four main subtasks; ours for the rest; never in any "
    "training text or the domain CLIP corpus); params `evaluation.instruction_variant`.")
SAMPLE_EFFICIENCY = UseCaseTable(
    "prompt_sample_efficiency", "annotated sample size", ("S-OnIS",), "video", "all annotated", {}, None,
    "S-OnIS from video demonstrations (Table 1's episodes, every level pooled per K) with its prompt theta_p "
    "trained on the first n annotated episodes (params `skills.s_onis.annotations`), its labels, Phi_dec and "
    "pi_tr retrained from them; the main model reads every annotated episode (`data.annotated_episodes`). The "
    "paper gives this as a figure without numbers (\"4 samples rarely solves even a single task (K = 1) ... 24 "
    "samples achieves robust performance for all K\"), so no paper number is shown.", by="K")
_RW_INTRO = ("**A stand-in for the paper's real-world videos, which this project does not have**: the eval video "
             "demonstrations re-rendered (their recorded actions replayed, the recorded states checked) in a shifted "
             "visual domain -- the camera moved and tilted, dimmer lights, every colour's hue and saturation changed "
             "(params `domain_shift`, `onis.envs.visual_shift`) -- then \"noisy\": color jitter + Gaussian noise + "
             "cutout at the noisyvisual settings, \"very noisy\": each setting doubled (`video_noise`). \"w/ "
             "fine-tune\": theta_p tuned from the trained prompt on ONE annotated demonstration (a train task) "
             "rendered in the same domain (`onis finetune-prompt`); z_L, which pi_tr knows, is kept. Stationary "
             "episodes of Table 1 (every K pooled). The \"No shift\" row is the main run (its fine-tune row: tuned "
             "on the unshifted demonstration). Paper numbers: its real-world rows wo/ noise, noisy, very noisy.")
REALWORLD = UseCaseTable(
    "realworld_noisy_finetune", "shifted-domain video (stand-in): success rate", ("S-OnIS", "S-OnIS w/ fine-tune"),
    "video", "No shift", PAPER_REALWORLD, None, _RW_INTRO, levels=("stationary",))
REALWORLD_MATCH = UseCaseTable(
    "realworld_noisy_finetune_skills", "shifted-domain video (stand-in): skills matching ratio",
    ("S-OnIS", "S-OnIS w/ fine-tune"), "video", "No shift", PAPER_REALWORLD_MATCH, None,
    "The same episodes: the fraction of each demonstration's K subtasks whose skill the inferred skill sequence "
    "names at the right position (`skill_match` of the results).", metric="skill_match", levels=("stationary",),
    variants_of="realworld_noisy_finetune")
TABLES: tuple[UseCaseTable, ...] = (NOISYVISUAL, NOVELLANGUAGE, SAMPLE_EFFICIENCY, REALWORLD, REALWORLD_MATCH)


_UNIT = {"score": "subtasks completed in order / K",
         "skill_match": "the demonstration's subtasks whose skill the inferred sequence names at its position / K"}


def _columns(tb: UseCaseTable, rows: dict) -> list:
    if tb.by == "method":
        return list(tb.methods)
    return sorted({k for r in rows.values() for eps in r.values() for _, k in eps.values()})


def _col_label(tb: UseCaseTable, col) -> str:
    return str(col) if tb.by == "method" else f"K = {col}"


def _eps(tb: UseCaseTable, row: dict, col) -> dict | None:
    """The episodes of one cell: a method's, or (by K) the one method's episodes with that K."""
    if tb.by == "method":
        return row.get(col)
    eps = row.get(tb.methods[0]) or {}
    return {k: v for k, v in eps.items() if v[1] == col}


def _episodes(r: dict, tb: UseCaseTable) -> dict:
    """{episode key: (metric, K)}; episodes without the metric (results written before
    ``skill_match`` existed) are left out."""
    return {tuple(e[k] for k in _KEY): (float(e[tb.metric]), int(e["K"])) for e in r["episodes"]
            if tb.metric in e and (tb.Ks is None or int(e["K"]) in tb.Ks)
            and (tb.levels is None or e["level"] in tb.levels)}


def collect(tb: UseCaseTable, main_paths: Sequence[str], ablation_paths: Sequence[str], variants) -> dict:
    """{row: {method: {episode key: (score, K)}}}: the clean row from the main run's results,
    one row per variant of the table (its label) from its results."""
    rows: dict = {}
    label = {v.name: v.label for v in variants}
    for p in main_paths:
        if not os.path.exists(p):
            continue
        with open(p) as f:
            r = json.load(f)
        if r.get("modality") == tb.modality and r.get("specs", "oneshot") == "oneshot" and r.get("method") in tb.methods:
            rows.setdefault(tb.clean, {})[r["method"]] = _episodes(r, tb)
    for p in ablation_paths:
        name = variant_of(p, variants)
        if name is None or not os.path.exists(p):
            continue
        with open(p) as f:
            r = json.load(f)
        if r.get("method") in tb.methods and r.get("modality") == tb.modality:
            rows.setdefault(label[name], {})[r["method"]] = _episodes(r, tb)
    return rows


def _cell(eps: dict | None) -> dict | None:
    if not eps:
        return None
    return score_cell(np.array([v[0] for v in eps.values()]))


def _paired(noisy: dict | None, clean: dict | None) -> dict | None:
    if not noisy or not clean:
        return None
    shared = sorted(noisy.keys() & clean.keys(), key=str)
    if len(shared) < 2:
        return None
    m, lo, hi = paired_interval([noisy[k][0] for k in shared], [clean[k][0] for k in shared])
    return {"mean": round(100 * m, 2), "ci": [round(100 * lo, 2), round(100 * hi, 2)], "episodes": len(shared)}


def use_case_table(tb: UseCaseTable, rows: dict, variants) -> tuple[str, dict]:
    """(markdown, metrics) of one table; empty without a variant's results."""
    order = [v.label for v in variants if v.label in rows]
    if not order:
        return "", {}
    clean = rows.get(tb.clean, {})
    cols = _columns(tb, rows)
    heads = [_col_label(tb, c) for c in cols]
    show = bool(tb.paper)
    lines = [f"### `{tb.name}` ({tb.title})", "",
             tb.intro + " Every row ran the SAME seeded episodes as the main run, so each difference is paired "
             "episode by episode. Cells: **ours [95% interval]" + (" (paper)" if show else "") + "**, "
             + _UNIT[tb.metric] + ".", "",
             "| | " + " | ".join(heads) + " |", "|---|" + "---:|" * len(cols)]
    for row in [tb.clean] + order:
        cells = [cell_text(_cell(_eps(tb, rows.get(row, {}), c)), tb.paper.get(row, {}).get(c), show_paper=show)
                 for c in cols]
        lines.append(f"| {row} | " + " | ".join(cells) + " |")
    lines += ["", "| | " + " | ".join(f"{h}: minus {tb.clean.lower()} (points)" for h in heads) + " |",
              "|---|" + "---:|" * len(cols)]
    metrics: dict = {}
    for v in variants:
        if v.label not in rows:
            continue
        diffs = {h: _paired(_eps(tb, rows[v.label], c), _eps(tb, clean, c)) for h, c in zip(heads, cols)}
        lines.append(f"| {v.label} | " + " | ".join(
            "–" if d is None else f"{d['mean']:+.1f} [{d['ci'][0]:+.1f}, {d['ci'][1]:+.1f}] ({d['episodes']})"
            for d in diffs.values()) + " |")
        entry = {"cells": {h: cell_metric(_cell(_eps(tb, rows[v.label], c))) for h, c in zip(heads, cols)},
                 "paired_difference": diffs}
        # a second metric of the same variants (skill_match) sits beside the success cells
        metrics[v.name] = ({"table": tb.table_key, "label": v.label, **entry} if tb.metric == "score"
                           else {tb.metric: entry})
    main = {h: cell_metric(_cell(_eps(tb, clean, c))) for h, c in zip(heads, cols)}
    metrics.setdefault("main", {})[tb.table_key] = ({"label": tb.clean, "cells": main} if tb.metric == "score"
                                                    else {tb.metric: {"cells": main}})
    return "\n".join(lines) + "\n", metrics


def use_case_figure(tb: UseCaseTable, rows: dict, variants, out_path: str) -> str:
    """Small multiples: one panel per column (a method, or one method's K), a bar per row (the
    clean run and each variant) in the method's fixed colour with its 95% interval, the paper's
    number as a hollow diamond."""
    from onis.report.figures import _plt, _save, legend_outside, method_color, paper_points

    plt = _plt()
    labels = [tb.clean] + [v.label for v in variants if v.label in rows]
    cols = _columns(tb, rows)
    fig, axes = plt.subplots(1, len(cols), figsize=(max(2.2 * len(cols), 3.0) + 0.4 * len(labels), 3.2),
                             squeeze=False, sharey=True)
    x = np.arange(len(labels))
    for ax, col in zip(axes[0], cols):
        method = col if tb.by == "method" else tb.methods[0]
        c = method_color(method)
        cells = [_cell(_eps(tb, rows.get(lab, {}), col)) for lab in labels]
        vals = [np.nan if cl is None else 100 * cl["score"] for cl in cells]
        err = [[0 if cl is None else 100 * (cl["score"] - cl["ci"][0]) for cl in cells],
               [0 if cl is None else 100 * (cl["ci"][1] - cl["score"]) for cl in cells]]
        ax.bar(x, vals, 0.7, color=c, alpha=0.85, yerr=err, capsize=2, error_kw={"elinewidth": 0.9})
        if tb.by == "method":
            paper_points(ax, x, [tb.paper.get(lab, {}).get(method) for lab in labels], "0.1")
        ax.set_xticks(x, labels, fontsize=7, rotation=30, ha="right")
        ax.set_title(_col_label(tb, col), fontsize=9)
        ax.set_ylim(0, 105)
        ax.grid(axis="y", color="0.9", lw=0.6)
    axes[0][0].set_ylabel("success (%)" if tb.metric == "score" else "skills matching ratio (%)")
    methods = list(tb.methods) if tb.by == "method" else [tb.methods[0]]
    legend_outside(fig, [(m, method_color(m)) for m in methods], paper=tb.by == "method" and bool(tb.paper))
    fig.suptitle(f"{tb.name}: {tb.title} (ours with 95% intervals)", fontsize=10)
    fig.tight_layout()
    return _save(fig, out_path)


def write_use_cases(main_paths: Sequence[str], ablation_paths: Sequence[str], variants,
                    figures_dir: str | None = None) -> tuple[str, dict, list]:
    """Every use-case table with results: (markdown, metrics, figures).  ``variants``: every
    ablation variant; those naming a table of :data:`TABLES` are its rows."""
    text, metrics, figs = [], {}, []
    for tb in TABLES:
        vs = [v for v in variants if v.table == tb.table_key]
        rows = collect(tb, main_paths, ablation_paths, vs)
        t, m = use_case_table(tb, rows, vs)
        if not t:
            continue
        text.append(t)
        main = m.pop("main")
        for k, v in m.items():
            metrics.setdefault(k, {}).update(v)
        for k, v in main.items():
            metrics.setdefault("main", {}).setdefault(k, {}).update(v)
        if figures_dir:
            figs.append(use_case_figure(tb, rows, vs, os.path.join(figures_dir, f"{tb.name}.png")))
    return "\n".join(text), metrics, figs
