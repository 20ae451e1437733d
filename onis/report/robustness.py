"""``fig:dynamics_robustness``: success on unseen dynamics relative to success on
the trained range, against |m|, for S-OnIS, U-OnIS and every language baseline, from the
``evaluate_robust_*`` artifacts (episode set ``robustness``: the eval tasks in stationary
dynamics, m ~ U(``robustness.m``), b = 0).

Per method and |m| bin (``robustness.bins``): the success rate (per-episode score = subtasks
completed in order / K, all K of ``evaluation.K`` pooled with equal weight) with the interval by
episode of Tables 1/2 (:func:`onis.utils.stats.mean_interval`), and the ratio to the method's success on the episodes with |m| inside
the trained range (|m| <= max |train_m|).  A ratio near 1 at large |m| is robustness.
"""
from __future__ import annotations

import json
import os
from typing import Sequence

import numpy as np

from onis.report.ablations import cell_metric
from onis.report.ablations import cell_text

ENTRY = "dynamics_robustness"


def load(paths: Sequence[str]) -> dict:
    """{method: [episode records]} of the results JSONs whose episode set is ``robustness``."""
    out: dict = {}
    for p in paths:
        if not os.path.exists(p):
            continue
        with open(p) as f:
            r = json.load(f)
        if r.get("specs") == "robustness":
            out[r["method"]] = r["episodes"]
    return out


def bin_label(lo: float, hi: float) -> str:
    return f"{lo:.2f}-{hi:.2f}"


def _rate(eps: list) -> dict | None:
    from onis.evaluate.harness import mean_ci

    if not eps:
        return None
    m, lo, hi = mean_ci([e["score"] for e in eps])
    return {"score": m, "ci": [lo, hi], "episodes": len(eps)}


def robustness(results: dict, bins: Sequence[float], m_train: float) -> dict:
    """{method: {"bins": {label: rate | None}, "trained": rate, "relative": {label: ratio | None}}}."""
    out = {}
    edges = list(bins)
    for method, eps in sorted(results.items()):
        am = np.abs([float(e["m"]) for e in eps])
        cells, rel = {}, {}
        trained = _rate([e for e, a in zip(eps, am) if a <= m_train + 1e-9])
        for i, (lo, hi) in enumerate(zip(edges, edges[1:])):
            last = i == len(edges) - 2
            sel = [e for e, a in zip(eps, am) if lo <= a < hi or (last and a == hi)]
            lab = bin_label(lo, hi)
            cells[lab] = _rate(sel)
            ok = cells[lab] is not None and trained is not None and trained["score"] > 0
            rel[lab] = cells[lab]["score"] / trained["score"] if ok else None
        out[method] = {"bins": cells, "trained": trained, "relative": rel}
    return out


def robustness_table(rob: dict, m_train: float) -> str:
    if not rob:
        return ""
    labels = list(next(iter(rob.values()))["bins"])
    lines = ["## `fig:dynamics_robustness`: unseen dynamics relative to the trained range", "",
             "Language instructions; the eval tasks in stationary dynamics (b = 0), m ~ U(`robustness.m`), binned by "
             f"|m|; the trained range is |m| <= {m_train:g}. Each cell: success rate in % [95% interval] and, after the "
             "x, its ratio to the method's success on the episodes inside the trained range (all K of `evaluation.K` "
             "pooled). The paper gives this as a figure only (no numbers); ours: "
             "`paper_figures/dynamics_robustness.png`.", "",
             "| method | trained range | " + " | ".join(f"\\|m\\| {b}" for b in labels) + " |",
             "|---|---:|" + "---:|" * len(labels)]
    for method, r in rob.items():
        cells = [cell_text(r["bins"][b], show_paper=False)
                 + ("" if r["relative"][b] is None else f" x{r['relative'][b]:.2f}") for b in labels]
        lines.append(f"| {method} | {cell_text(r['trained'], show_paper=False)} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def robustness_figure(rob: dict, bins: Sequence[float], m_train: float, out_path: str) -> str:
    """Two panels: success per |m| bin with its 95% interval, and the ratio to the method's own
    success inside the trained range; one fixed colour per method (no paper numbers: a figure there)."""
    from onis.report.figures import _plt, _save, interval_points, legend_outside, method_color

    plt = _plt()
    centers = [(lo + hi) / 2 for lo, hi in zip(bins, bins[1:])]
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(8.4, 3.2))
    for n, (method, r) in enumerate(rob.items()):
        c = method_color(method)
        off = [x + 0.006 * (n - (len(rob) - 1) / 2) for x in centers]
        interval_points(ax, off, list(r["bins"].values()), c)
        ax2.plot(centers, [np.nan if v is None else v for v in r["relative"].values()], marker="o", ms=4, color=c)
    for a in (ax, ax2):
        a.axvline(m_train, color="0.5", ls="--", lw=1)
        a.set_xlabel("|m| (bin centre)")
        a.grid(axis="y", color="0.9", lw=0.6)
    ax.text(m_train, 102, " trained |m|", va="top", fontsize=7, color="0.4")
    ax.set_ylim(-3, 105)
    ax.set_ylabel("success rate (%)")
    ax2.axhline(1.0, color="0.8", lw=0.8)
    ax2.set_ylabel("relative to the trained range")
    fig.suptitle("dynamics robustness (language, stationary, b = 0): ours with 95% intervals", fontsize=10)
    legend_outside(fig, [(m, method_color(m)) for m in rob], paper=False)
    fig.tight_layout()
    return _save(fig, out_path)


def metrics_entry(rob: dict) -> dict:
    return {"table": "fig:dynamics_robustness", "methods": {
        m: {"trained": cell_metric(r["trained"]), "cells": {b: cell_metric(c) for b, c in r["bins"].items()},
            "relative": {b: None if v is None else round(v, 4) for b, v in r["relative"].items()}}
        for m, r in rob.items()}}


def write_robustness(paths: Sequence[str], bins: Sequence[float], m_train: float,
                     figures_dir: str) -> tuple[str, list, dict]:
    """(markdown, figures, metrics entry) -- all empty without robustness results."""
    rob = robustness(load(paths), bins, m_train)
    if not rob:
        return "", [], {}
    fig = robustness_figure(rob, bins, m_train, os.path.join(figures_dir, "dynamics_robustness.png"))
    return robustness_table(rob, m_train), [fig], metrics_entry(rob)
