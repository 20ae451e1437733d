"""``results/metrics.json``: every number of the one-shot tables, machine-readable
(git-tracked, a DVC metrics file: ``dvc metrics show``, ``dvc metrics diff``).  Written by
``onis report`` from the evaluation artifacts only.  Schema (percent, 2 decimals)::

    {"profile": "quick", "backbone": "...", "interval_method": "...",
     "seeds":    {METHOD: the training seeds behind its cells (the fewest over its modalities and tables)},
     "oneshot":  {METHOD: {MODALITY: {"K1": {LEVEL: percent}, "K2": ..., "K4": ...}}},
     "ceiling":  {METHOD: {"true_skills": {"K1": {LEVEL: percent}, ...}}},
     "unseen_stationary": {METHOD: {"language": {"K1": {"stationary": percent}, ...}}},
     "intervals": {"oneshot" | "ceiling" | "unseen_stationary": the same nesting with [low, high]},
     "episodes":  {"oneshot" | "ceiling" | "unseen_stationary": {METHOD: {MODALITY: n}}},
     "paper":     {"oneshot": the same nesting, the paper's Tables 1/2 (Multi-DT from tbl:multi_dt)},
     "ablations": {VARIANT: {"table": PAPER_TABLE, "label": COLUMN,
                             "cells": {ROW: {"percent", "ci": [low, high], "episodes"} | null},
                             "paired_difference": {"mean", "ci", "episodes", "paper_expects": "below" | "above",
                                                   "paper_direction"} | null},
                   "main": {PAPER_TABLE: {"label": COLUMN, "cells": {ROW: ...}}},
                   "dynamics_robustness": {"table": "fig:dynamics_robustness",
                                           "methods": {METHOD: {"trained": CELL, "cells": {BIN: CELL},
                                                                "relative": {BIN: ratio | null}}}}}}

     "skills":    {ENCODER: {MODALITY: {"eval" | "val": {"per_step", "sequence_match", "clause_accuracy"}}}}
     "provenance": {"jobs", "current", "commits": [...], "stale_code" | "stale_params" | "missing": [JOB, ...]}

"provenance" (present when the report checked it, ``onis.utils.provenance``): of the jobs upstream of
the report, how many were made by the current code and params, by which commits, and which not.

"skills" (present when the report reads ``semantic_eval.json``): how well each skill encoder's
skills follow the demonstrations' subtasks (``onis.skills.evaluate``), in percent, on the eval-task
demonstrations (``eval``) and the validation demonstrations of the train tasks (``val``):
``per_step`` the steps whose skill is the step's true subtask, ``sequence_match`` the demonstrations
whose skill sequence (repeats collapsed) is their subtask sequence, ``clause_accuracy`` the
instruction clauses given their true subtask (language only; ``null`` for video).  ENCODER:
``S-OnIS`` | ``U-OnIS``.

VARIANT: an ablation's name in ``onis.variants`` (``pairs_fixed1``, ``with_vq``, ...); ROW: a
row of that table (``Unseen Stationary`` | ``Non-Stationary``, ``K | LEVEL``, or for ``long_horizon``
``MODALITY | K = k``, MODALITY ``true_skills`` for its ceiling row; ``long_horizon`` also holds
``"failures": {MODALITY: {SUBTASK: {"reached", "stopped"}}}``); "ablations"
is present once an ablation has results (``onis.report.ablations``).

METHOD: the tables' column names (``S-OnIS``, ``U-OnIS``, ``BC-Z``, ``V-DT``, ``L-DT``,
``Multi-DT``, ``V-SPiRL``, ``L-SPiRL``; ``S-OnIS w/ VQ``: the paper's model, variant ``with_vq``);
MODALITY: ``video`` | ``language`` (``true_skills`` for the ceiling); LEVEL: ``stationary`` | ``low`` | ``medium`` | ``high``.
"""
from __future__ import annotations

from typing import Sequence

from onis.constants import CEILING_MODALITY, LEVELS

SECTIONS = ("oneshot", "ceiling", "unseen_stationary")


def _section(r: dict) -> str:
    if r.get("specs", "oneshot") == "unseen_stationary":
        return "unseen_stationary"
    return "ceiling" if r["modality"] == CEILING_MODALITY else "oneshot"


def _put(d: dict, method: str, modality: str, K: int, level: str, value) -> None:
    d.setdefault(method, {}).setdefault(modality, {}).setdefault(f"K{K}", {})[level] = value


def _sorted(d: dict) -> dict:
    """Methods and modalities by name, K ascending, levels in LEVELS order."""
    return {m: {mod: {k: {lv: ks[k][lv] for lv in LEVELS if lv in ks[k]} for k in sorted(ks, key=lambda x: int(x[1:]))}
                for mod, ks in sorted(mods.items())} for m, mods in sorted(d.items())}


def collect(profile: str, backbone: str, paths: Sequence[str], replicates: Sequence[str] = (),
            extra: Sequence[tuple[str, str]] = ()) -> dict:
    """The tables' cells from the results JSONs ``paths`` (the main run) and ``replicates`` (the
    same evaluations of other training seeds: the cell is the mean over the seeds, the interval
    two-level, :func:`onis.report.oneshot.load_results`); ``extra``: the paper-model column's
    results (``[(path, column)]``)."""
    from onis.report.oneshot import load_results
    from onis.report.paper import PAPER_MULTI_DT, PAPER_ONESHOT
    from onis.utils.stats import INTERVAL_METHOD

    vals = {s: {} for s in SECTIONS}
    ivs = {s: {} for s in SECTIONS}
    eps: dict = {s: {} for s in SECTIONS}
    seeds: dict = {}
    for specs in ("oneshot", "unseen_stationary"):
        for (mod, method), res in load_results(paths, specs, replicates, extra).items():
            sec = _section({"specs": specs, "modality": mod})
            eps[sec].setdefault(method, {})[mod] = res["episodes"]
            if sec != "ceiling":
                seeds[method] = min(seeds.get(method, res["seeds"]), res["seeds"])
            for (K, lv), row in res["rows"].items():   # the cells and intervals of the report, from the episodes
                if row.get("score") is None:
                    continue
                _put(vals[sec], method, mod, K, lv, round(100 * row["score"], 2))
                _put(ivs[sec], method, mod, K, lv, [round(100 * row["ci_low"], 2), round(100 * row["ci_high"], 2)])
    paper: dict = {}
    for mod, table in PAPER_ONESHOT.items():
        for (K, lv), cols in table.items():
            for m, v in cols.items():
                _put(paper, m, mod, K, lv, v)
    for (K, lv), cols in PAPER_MULTI_DT.items():
        _put(paper, "Multi-DT", "language", K, lv, cols["Multi-DT"])
    return {"profile": profile, "backbone": backbone, "interval_method": INTERVAL_METHOD,
            "seeds": dict(sorted(seeds.items())),
            **{s: _sorted(vals[s]) for s in SECTIONS},
            "intervals": {s: _sorted(ivs[s]) for s in SECTIONS},
            "episodes": {s: {m: dict(sorted(v.items())) for m, v in sorted(eps[s].items())} for s in SECTIONS},
            "paper": {"oneshot": _sorted(paper)}}


SKILL_METRICS = {"per_step": "accuracy", "sequence_match": "sequence_match", "clause_accuracy": "clause_accuracy"}


def skills_block(semantic_eval: dict) -> dict:
    """The "skills" entry from ``semantic_eval.json`` (see the module docstring)."""
    from onis.constants import MODALITIES, method_name

    splits = {"eval": semantic_eval.get("encoders", {}), "val": semantic_eval.get("validation", {}).get("encoders", {})}
    out: dict = {}
    for sp, encs in splits.items():
        for enc, r in sorted(encs.items()):
            for mod in MODALITIES:
                row = r.get(mod)
                if row is None:
                    continue
                out.setdefault(method_name(enc), {}).setdefault(mod, {})[sp] = {
                    k: (None if row.get(src) is None else round(100 * float(row[src]), 2)) for k, src in SKILL_METRICS.items()}
    return out


def write_metrics(path: str, profile: str, backbone: str, paths: Sequence[str], ablations: dict | None = None,
                  skills: dict | None = None, provenance: dict | None = None, replicates: Sequence[str] = (),
                  extra: Sequence[tuple[str, str]] = ()) -> dict:
    from onis.utils.io import atomic_write_json

    m = collect(profile, backbone, paths, replicates, extra)
    if provenance is not None:
        m["provenance"] = provenance
    if skills:
        m["skills"] = skills
    if ablations:
        m["ablations"] = ablations
    check_schema(m)   # a malformed file is never written
    atomic_write_json(path, m)
    return m


def check_schema(m: dict) -> None:
    """Raise ValueError where ``m`` does not follow the schema of the module docstring."""
    for k in ("profile", "backbone", "interval_method", "seeds", *SECTIONS, "intervals", "episodes", "paper"):
        if k not in m:
            raise ValueError(f"metrics.json: missing key {k!r}")
    for method, n in m["seeds"].items():
        if not (isinstance(n, int) and n >= 1) or method not in m["oneshot"] and method not in m["unseen_stationary"]:
            raise ValueError(f"metrics.json: seeds.{method} = {n!r} (the training seeds behind a table method's cells)")
    for sec in SECTIONS:
        for method, mods in m[sec].items():
            for mod, ks in mods.items():
                if mod not in ("video", "language", CEILING_MODALITY):
                    raise ValueError(f"metrics.json: {sec}.{method}: unknown modality {mod!r}")
                for k, levels in ks.items():
                    if not (k.startswith("K") and k[1:].isdigit()):
                        raise ValueError(f"metrics.json: {sec}.{method}.{mod}: bad K key {k!r}")
                    for lv, v in levels.items():
                        if lv not in LEVELS or not isinstance(v, (int, float)) or not 0 <= v <= 100:
                            raise ValueError(f"metrics.json: {sec}.{method}.{mod}.{k}.{lv} = {v!r}")
                        lo, hi = m["intervals"][sec][method][mod][k][lv]
                        if not lo <= v <= hi:
                            raise ValueError(f"metrics.json: {sec}.{method}.{mod}.{k}.{lv}: {v} outside [{lo}, {hi}]")
                        if not lo < hi:
                            raise ValueError(f"metrics.json: {sec}.{method}.{mod}.{k}.{lv}: zero-wide interval [{lo}, {hi}]")
    if "provenance" in m:
        from onis.utils.provenance import STATUSES

        pv = m["provenance"]
        need = {"jobs", "current", "commits", *STATUSES[1:]}
        if set(pv) != need or pv["current"] + sum(len(pv[s]) for s in STATUSES[1:]) != pv["jobs"]:
            raise ValueError(f"metrics.json: provenance needs the keys {sorted(need)}, its jobs counted once")
    for enc, mods in m.get("skills", {}).items():
        for mod, splits in mods.items():
            if mod not in ("video", "language"):
                raise ValueError(f"metrics.json: skills.{enc}: unknown modality {mod!r}")
            for sp, row in splits.items():
                if sp not in ("eval", "val") or set(row) != set(SKILL_METRICS):
                    raise ValueError(f"metrics.json: skills.{enc}.{mod}.{sp}: need the split eval | val with the keys "
                                     f"{sorted(SKILL_METRICS)}")
                for k, v in row.items():
                    if v is not None and not (isinstance(v, (int, float)) and 0 <= v <= 100):
                        raise ValueError(f"metrics.json: skills.{enc}.{mod}.{sp}.{k} = {v!r}")
    for name, a in m.get("ablations", {}).items():
        tables = a.values() if name == "main" else a["methods"].values() if name == "dynamics_robustness" else [a]
        for t in tables:
            for row, c in t.get("cells", {}).items():
                if c is None:
                    continue
                lo, hi = c["ci"] if c["ci"] is not None else (c["percent"], c["percent"])
                if not (0 <= c["percent"] <= 100 and lo - 1e-9 <= c["percent"] <= hi + 1e-9):
                    raise ValueError(f"metrics.json: ablations.{name}.{row} = {c!r}")
                if c["ci"] is not None and not lo < hi:
                    raise ValueError(f"metrics.json: ablations.{name}.{row}: zero-wide interval {c['ci']}")
            pd = t.get("paired_difference")
            for d in ([pd] if isinstance(pd, dict) and "ci" in pd else (pd or {}).values()):
                if d is not None and d.get("ci") is not None and not d["ci"][0] < d["ci"][1]:
                    raise ValueError(f"metrics.json: ablations.{name}: zero-wide paired interval {d['ci']}")
