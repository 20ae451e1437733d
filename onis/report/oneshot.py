"""Tables 1 (`main:visual`), 2 (`main:language`), `tbl:multi_dt` and
`table:language_stationary` of ``results/tables.md`` and the figure
``paper_figures/oneshot_levels.png``, from the evaluation artifacts (``results/eval/*.json``,
written by :mod:`onis.evaluate.stage` and the baselines, :mod:`onis.baselines.stage`) only.
A JSON's ``specs`` field says which episodes it holds: ``oneshot`` (Tables 1/2 and
`tbl:multi_dt`) or ``unseen_stationary`` (`table:language_stationary`).

Each cell: our success rate (mean per-episode score = subtasks completed in order / K)
with its 95% interval, and the paper's number in parentheses.  A method without an
artifact shows only the paper's number.
"""
from __future__ import annotations

import json
import math
import os
from typing import Sequence

import numpy as np

from onis.constants import LEVELS, MODALITIES
from onis.report.paper import PAPER_LANGUAGE_STATIONARY, PAPER_MULTI_DT, PAPER_ONESHOT
from onis.utils.stats import INTERVAL_METHOD

TITLES = {"video": ("Table 1 (`main:visual`): one-shot imitation from a video demonstration", "video"),
          "language": ("Table 2 (`main:language`): one-shot imitation from a language instruction", "language")}
# methods shown in a table of their own, not in Tables 1/2
OWN_TABLE = {"Multi-DT"}
_CELL_NOTE = ("Success rate in %: **ours [95% interval] (paper)**; per episode, subtasks completed in order / K; "
              "the cell is the mean over its episodes (with several training seeds: the mean of the seeds' means), "
              "an interval is by episode (an episode is one trial: " + INTERVAL_METHOD
              + "). Methods without an artifact show only the paper's number.")


def load_results(paths: Sequence[str], specs: str = "oneshot", replicates: Sequence[str] = (),
                 extra: Sequence[tuple[str, str]] = ()) -> dict:
    """{(modality, method): {(K, level): summary row}} plus the raw records, of the results
    JSONs whose episode set is ``specs``.  The rows are recomputed from the episodes
    (:func:`onis.evaluate.harness.summarise_runs`), so every table's interval is the report's.
    ``replicates``: the same evaluations of other training seeds (the seed variants); a cell with
    replicates is the mean over the seeds with the two-level interval, ``seeds`` says how many.
    ``records`` stay the main run's (the paired comparisons pair the main seed's episodes).
    ``extra``: ``[(path, column)]``, S-OnIS results of a variant shown as a column of their own
    beside S-OnIS (``beside``; the paper's model, ``onis.variants.PAPER_MODEL``), one seed."""
    from onis.evaluate.harness import summarise_runs

    def read(ps):
        out = {}
        for p in ps:
            with open(p) as f:
                r = json.load(f)
            if r.get("specs", "oneshot") == specs:
                out.setdefault((r["modality"], r["method"]), []).append((p, r))
        return out

    def entry(p, r, runs, **more):
        rows = summarise_runs(runs)
        return {"rows": {(int(s["K"]), s["level"]): s for s in rows}, "path": p, "episodes": sum(len(x) for x in runs),
                "seeds": len(runs), "records": r["episodes"], "throughput": r.get("throughput", {}), **more}

    reps = read(replicates)
    out: dict = {}
    for key, ((p, r), *_) in read(paths).items():
        out[key] = entry(p, r, [r["episodes"]] + [x["episodes"] for _, x in reps.get(key, [])])
    for p, column in extra:
        for (mod, method), ((_, r), *_) in read([p]).items():
            out[(mod, column)] = entry(p, r, [r["episodes"]], beside=method)
    return out


def _cell(row: dict | None, paper: float | None, show_paper: bool = True) -> str:
    """``ours [interval] (paper)``; without ``show_paper`` (a table the paper lacks) no parentheses."""
    pp = f" ({'–' if paper is None else f'{paper:.1f}'})" if show_paper else ""
    if row is None or row.get("score") is None or math.isnan(row["score"]):
        return f"–{pp}"
    lo, hi = row.get("ci_low"), row.get("ci_high")
    ci = "" if lo is None or (isinstance(lo, float) and math.isnan(lo)) else f" [{100 * lo:.0f}, {100 * hi:.0f}]"
    return f"{100 * row['score']:.1f}{ci}{pp}"


def oneshot_table(results: dict, modality: str) -> str:
    title, _ = TITLES[modality]
    return levels_table(results, modality, PAPER_ONESHOT[modality], title)


def multi_dt_table(results: dict) -> str:
    return levels_table(results, "language", PAPER_MULTI_DT,
                        "Table `tbl:multi_dt`: one-shot imitation from a language instruction, with Multi-game DT",
                        extra=False)


def levels_table(results: dict, modality: str, paper: dict, title: str, extra: bool = True) -> str:
    """One row per (K, level), one column per method of ``paper`` (plus, with ``extra``, our
    methods of this modality that the paper's table lacks, e.g. V-DT)."""
    methods = list(next(iter(paper.values())).keys())
    beside = {m: r["beside"] for (mod, m), r in results.items() if mod == modality and r.get("beside")}
    if extra:
        methods += sorted(m for (mod, m) in results if mod == modality and m not in methods and m not in OWN_TABLE
                          and m not in beside)
        for m, b in sorted(beside.items()):   # a variant's column right after the method it varies
            if b in methods:
                methods.insert(methods.index(b) + 1, m)
    ks = sorted({K for (K, _) in paper} | {K for m in methods if (modality, m) in results
                                             for (K, _) in results[(modality, m)]["rows"]})
    out = [f"## {title}", "", _CELL_NOTE + " " + _episodes_note(results, modality, methods), "",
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
                cells.append(_cell(row, paper.get((K, lv), {}).get(beside.get(m, m))))
            out.append(f"| {K} | {lv} | " + " | ".join(cells) + " |")
    if "S-OnIS" in methods:
        out += ["", ordering_note(results, modality, ks, methods)]
    for m, b in beside.items():
        if m in methods:
            out += ["", f"*{m}*: {b} of the variant that quantizes h (`dynamics_encoder.vq: true`), the paper's own "
                        f"model, one training seed; its parentheses hold the paper's {b} number. Our main {b} keeps h "
                        f"continuous (docs/method.md says why, and that the eval ablation was seen before the switch)."]
    return "\n".join(out) + "\n"


def ordering_note(results: dict, modality: str, ks, methods, reference: str = "S-OnIS") -> str:
    """Where the paper's ordering fails: the rows in which a baseline among ``methods`` scores at
    least ``reference``."""
    from onis.baselines.registry import BASELINES

    baselines = {m for b in BASELINES.values() for m in b.methods} & set(methods)
    ref = results.get((modality, reference), {}).get("rows", {})
    rows = []
    for K in ks:
        for lv in LEVELS:
            if (K, lv) not in ref:
                continue
            best = max(((results[(modality, m)]["rows"][(K, lv)]["score"], m) for m in baselines
                        if (modality, m) in results and (K, lv) in results[(modality, m)]["rows"]), default=None)
            if best is not None and best[0] >= ref[(K, lv)]["score"]:
                rows.append(f"K = {K} {lv} ({best[1]} {100 * best[0]:.1f} vs {100 * ref[(K, lv)]['score']:.1f})")
    if not ref:
        return f"{reference} has no artifact here."
    return (f"Rows where a baseline scores at least {reference}: " + "; ".join(rows) + "." if rows
            else f"{reference} is above every baseline in every row.")


def _episodes_note(results: dict, modality: str, methods) -> str:
    n = {m: results[(modality, m)] for m in methods if (modality, m) in results}
    return "Episodes per method (training seeds): " + (", ".join(f"{m} {r['episodes']} ({r.get('seeds', 1)})"
                                                                  for m, r in n.items()) or "none yet") + "."


def unseen_stationary_table(results: dict) -> str:
    """`table:language_stationary`: language, unseen stationary dynamics, one row per K
    (``results`` loaded with ``specs="unseen_stationary"``)."""
    paper = PAPER_LANGUAGE_STATIONARY
    methods = list(next(iter(paper.values())).keys())
    ks = sorted(set(paper) | {K for m in methods if ("language", m) in results for (K, _) in results[("language", m)]["rows"]})
    out = ["## Table `table:language_stationary`: language instructions, unseen stationary dynamics", "",
           "The paper's protocol: the SEEN tasks (`evaluation.tasks` train tasks, round-robin over their first subtask; their episode-level "
           "instructions) in unseen stationary dynamics, m ~ U(`evaluation.unseen_m`) = U[-0.6, 0] by default, b = 0; "
           "m < -0.3 is beyond every training config. " + _CELL_NOTE + " " + _episodes_note(results, "language", methods), "",
           "| K | " + " | ".join(methods) + " |", "|---|" + "---:|" * len(methods)]
    for K in ks:
        cells = [_cell(results.get(("language", m), {}).get("rows", {}).get((K, "stationary")), paper.get(K, {}).get(m))
                 for m in methods]
        out.append(f"| {K} | " + " | ".join(cells) + " |")
    return "\n".join(out) + "\n"


def oneshot_figure(results: dict, out_path: str) -> str:
    """Small multiples: one panel per (modality, K), success per level for every method in its
    fixed colour, ours with the 95% interval, the paper's number as a hollow diamond."""
    from onis.report.figures import _plt, _save, interval_points, legend_outside, method_color, paper_points

    plt = _plt()
    mods = [m for m in MODALITIES if any(k[0] == m for k in results)] or ["video"]
    ks = sorted({K for (mod, _), r in results.items() if mod in mods for K, _ in r["rows"]}) or [1]
    fig, axes = plt.subplots(len(mods), len(ks), figsize=(3.1 * len(ks), 2.6 * len(mods)), squeeze=False,
                             sharey=True)
    methods = sorted({m for (mod, m) in results if mod in mods})
    x = np.arange(len(LEVELS))
    for i, mod in enumerate(mods):
        here = [m for m in methods if (mod, m) in results]
        for j, K in enumerate(ks):
            ax = axes[i][j]
            for n, method in enumerate(here):
                r = results[(mod, method)]
                off = x + 0.5 * (n - (len(here) - 1) / 2) / max(len(here), 1)
                cells = [None if (K, lv) not in r["rows"] else
                         {"score": r["rows"][(K, lv)]["score"], "ci": [r["rows"][(K, lv)]["ci_low"],
                                                                      r["rows"][(K, lv)]["ci_high"]]} for lv in LEVELS]
                c = method_color(method)
                interval_points(ax, off, cells, c)
                paper = PAPER_MULTI_DT if method in OWN_TABLE else PAPER_ONESHOT[mod]
                src = r.get("beside", method)
                paper_points(ax, off, [paper.get((K, lv), {}).get(src) for lv in LEVELS], c)
            ax.set_title(f"{mod}, K = {K}", fontsize=9)
            ax.set_xticks(x, LEVELS, fontsize=7, rotation=20)
            ax.set_ylim(-3, 105)
            ax.grid(axis="y", color="0.9", lw=0.6)
            if j == 0:
                ax.set_ylabel("success rate (%)")
    legend_outside(fig, [(m, method_color(m)) for m in methods])
    fig.suptitle("One-shot imitation (Tables 1/2, tbl:multi_dt): ours with 95% intervals, the paper as diamonds",
                 fontsize=10)
    fig.tight_layout()
    return _save(fig, out_path)


def protocol_notes(Ks: Sequence[int] = (1, 2, 4)) -> str:
    """What the one-shot protocol does and does not hold out, computed from the task split."""
    from onis.envs import EVAL_TASK_IDS, TASKS, TRAIN_TASK_IDS

    rows = []
    for K in Ks:
        train = {tuple(TASKS[i][:K]) for i in TRAIN_TASK_IDS}
        ev = [tuple(TASKS[i][:K]) for i in EVAL_TASK_IDS]
        seen = sum(p in train for p in ev)
        rows.append(f"| {K} | {len(set(ev))} | {seen} of {len(ev)} |")
    return "\n".join([
        "## Protocol notes", "",
        "* Tables 1 and 2 run the EVAL tasks (`onis.envs.EVAL_TASK_IDS`: orders of the four subtasks that no training "
        "episode follows in full). At K = 1 and K = 2 only the first K subtasks are imitated, and every eval-task "
        "prefix of that length is also a prefix of some TRAIN task (table below): there the K = 1/2 columns measure "
        "one-shot imitation in unseen dynamics of seen subtask orders; only K = 4 is an unseen order.",
        "* `table:language_stationary` follows the paper: the SEEN (train) tasks in unseen stationary dynamics.",
        "* Model and design choices are made on the VALIDATION split (demonstrations of the train tasks at training "
        "dynamics, own seeds; \"Model selection\" below the semantic-skills table); the eval-task demonstrations are "
        "read only by the final evaluation stages (`eval_skills`' eval split, the `evaluate_*` stages, this report).",
        "* No training corpus follows an eval-task order beyond the prefixes that train tasks share: the domain CLIP "
        "corpus draws its prefixes from train tasks only (`onis.clip.domain.train_prefixes`).",
        "* **What Table 2 measures for S-OnIS**: its instructions' clauses are the skill class texts themselves (each "
        "eval clause has cosine 1.0 with its learned skill's text), so S-OnIS language in Table 2 tests pi_tr and "
        "Phi_dec, not the language encoder; `table:novellanguage` (rephrased instructions) is the test of the "
        "language side.",
        "* **Choices not made on validation**: `env.w_scale = 0.8` was chosen with the scripted expert on the Tables "
        "1/2 episodes (the nearest setting at which the compensating expert keeps >= 95% full-task in every cell); "
        "the long-horizon chain's `label_in_order` was argued partly from its eval-order ceiling; the main model's "
        "continuous h (`dynamics_encoder.vq: false`) was adopted after the eval-episode ablation had shown "
        "\"w/ Contra, wo/ VQ\" above the VQ model (hence the paper's model as its own column, *S-OnIS w/ VQ*).",
        "* **DT's reward** is the environment's subtask counter (the per-subtask reward: 1 per subtask completed in "
        "order); its return-to-go is the share of the K subtasks still to do.",
        "* **Seeds**: a cell with several training seeds (the seed variants, `onis.variants.SEED_KEYS`) is the mean "
        "of the seeds' means with a two-level interval; the ablation and use-case variants are one seed each, "
        "paired with the main seed; the drop table and the failure breakdowns read the main seed's episodes.",
        "", "| K | distinct eval-task prefixes | eval tasks whose K-prefix is a train-task prefix |", "|---|---:|---:|",
        *rows, ""])


def write_oneshot(paths: Sequence[str], figures_dir: str, replicates: Sequence[str] = (),
                  extra: Sequence[tuple[str, str]] = ()) -> tuple[str, list[str]]:
    """Tables 1/2, the drop table, `tbl:multi_dt`, `table:language_stationary` and the figure;
    ``replicates``, ``extra``: :func:`load_results`'."""
    paths = [p for p in paths if os.path.exists(p)]
    replicates = [p for p in replicates if os.path.exists(p)]
    res = load_results(paths, replicates=replicates, extra=extra)
    from onis.report.nonstationarity import drop_table

    text = "\n".join([protocol_notes()] + [oneshot_table(res, m) for m in MODALITIES] + [drop_table(res)[0]]
                     + [multi_dt_table(res)]
                     + [unseen_stationary_table(load_results(paths, specs="unseen_stationary", replicates=replicates))])
    fig = oneshot_figure(res, os.path.join(figures_dir, "oneshot_levels.png"))
    return text, [fig]
