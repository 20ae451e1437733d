"""Tables 1 (`main:visual`) and 2 (`main:language`) of ``results/tables.md`` and the
figure ``paper_figures/oneshot_levels.png``, from the evaluation artifacts
(``results/eval/*.json``, written by :mod:`onis.evaluate.stage` and the baselines) only.

Each cell: our success rate (mean per-episode score = subtasks completed in order / K)
with its 95% interval, and the paper's number in parentheses.  A method without an
artifact shows only the paper's number.
"""
from __future__ import annotations

import json
import math
import os
from typing import Sequence

from onis.report.paper import PAPER_ONESHOT

LEVELS = ("stationary", "low", "medium", "high")
TITLES = {"video": ("Table 1 (`main:visual`): one-shot imitation from a video demonstration", "video"),
          "language": ("Table 2 (`main:language`): one-shot imitation from a language instruction", "language")}


def load_results(paths: Sequence[str]) -> dict:
    """{(modality, method): {(K, level): summary row}} plus the raw records."""
    out: dict = {}
    for p in paths:
        with open(p) as f:
            r = json.load(f)
        out[(r["modality"], r["method"])] = {"rows": {(int(s["K"]), s["level"]): s for s in r["summary"]},
                                             "path": p, "episodes": len(r["episodes"]),
                                             "throughput": r.get("throughput", {})}
    return out


def _cell(row: dict | None, paper: float | None) -> str:
    pp = "–" if paper is None else f"{paper:.1f}"
    if row is None or row.get("score") is None or math.isnan(row["score"]):
        return f"– ({pp})"
    lo, hi = row.get("ci_low"), row.get("ci_high")
    ci = "" if lo is None or (isinstance(lo, float) and math.isnan(lo)) else f" [{100 * lo:.0f}, {100 * hi:.0f}]"
    return f"{100 * row['score']:.1f}{ci} ({pp})"


def oneshot_table(results: dict, modality: str) -> str:
    paper = PAPER_ONESHOT[modality]
    methods = list(next(iter(paper.values())).keys())
    ours = [m for (mod, m) in results if mod == modality and m not in methods]
    methods = methods + sorted(ours)
    title, _ = TITLES[modality]
    n = {m: results[(modality, m)]["episodes"] for m in methods if (modality, m) in results}
    ks = sorted({K for (K, _) in paper} | {K for m in methods if (modality, m) in results
                                             for (K, _) in results[(modality, m)]["rows"]})
    out = [f"## {title}", "",
           "Success rate in %: **ours [95% interval] (paper)**; per episode, subtasks completed in order / K; "
           "an interval is the normal approximation over the episodes of the cell. "
           "Methods without an artifact show only the paper's number. Episodes per method: "
           + (", ".join(f"{m} {k}" for m, k in n.items()) or "none yet") + ".", "",
           "| K | non-st. | " + " | ".join(methods) + " |",
           "|---|---|" + "---:|" * len(methods)]
    for K in ks:
        for lv in LEVELS:
            if not any((modality, m) in results and (K, lv) in results[(modality, m)]["rows"] for m in methods) \
                    and (K, lv) not in paper:
                continue
            cells = []
            for m in methods:
                row = results.get((modality, m), {}).get("rows", {}).get((K, lv))
                cells.append(_cell(row, paper.get((K, lv), {}).get(m)))
            out.append(f"| {K} | {lv} | " + " | ".join(cells) + " |")
    return "\n".join(out) + "\n"


def oneshot_figure(results: dict, out_path: str) -> str:
    from onis.report.figures import _plt, _save

    plt = _plt()
    mods = [m for m in ("video", "language") if any(k[0] == m for k in results)] or ["video"]
    fig, axes = plt.subplots(1, len(mods), figsize=(5.2 * len(mods), 3.2), squeeze=False)
    for ax, mod in zip(axes[0], mods):
        for (mm, method), r in sorted(results.items()):
            if mm != mod:
                continue
            for K in sorted({K for K, _ in r["rows"]}):
                lv = [lv for lv in LEVELS if (K, lv) in r["rows"]]
                y = [100 * r["rows"][(K, v)]["score"] for v in lv]
                ax.plot(lv, y, marker="o", label=f"{method} K={K}")
        ax.set_title(f"one-shot imitation ({mod})", fontsize=10)
        ax.set_ylim(0, 105)
        ax.set_ylabel("success rate (%)")
        ax.set_xlabel("non-stationarity level")
        ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    return _save(fig, out_path)


def write_oneshot(paths: Sequence[str], figures_dir: str) -> tuple[str, list[str]]:
    res = load_results([p for p in paths if os.path.exists(p)])
    text = "\n".join(oneshot_table(res, m) for m in ("video", "language"))
    fig = oneshot_figure(res, os.path.join(figures_dir, "oneshot_levels.png"))
    return text, [fig]
