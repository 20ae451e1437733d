"""The "Seed spread" table of ``results/tables.md``: every method's cells of Tables 1/2,
``tbl:multi_dt``, ``table:language_stationary`` (``specs`` ``unseen_stationary``) and the ceiling
for the main run and each training-seed replicate (variants ``seed<N>`` of :mod:`onis.variants`;
stage ``seed_spread`` -> ``results/seeds/spread.json``)."""
from __future__ import annotations

import json
import os

from onis.constants import LEVELS


def spread(runs: dict[str, list[str]], seed_keys=()) -> dict:
    """Per episode set (``specs``), method, modality, K and level: the score of every run
    (``{"main": [paths of its results JSONs], "seed1": [...], ...}``) and their range."""
    cells: dict = {}
    for run, paths in runs.items():
        for p in paths:
            with open(p) as f:
                r = json.load(f)
            for row in r["summary"]:
                key = (r.get("specs", "oneshot"), r["method"], r["modality"], int(row["K"]), row["level"])
                cells.setdefault(key, {})[run] = row["score"]
    rows = []
    for (specs, method, modality, K, level), by_run in sorted(cells.items()):
        v = list(by_run.values())
        rows.append({"specs": specs, "method": method, "modality": modality, "K": K, "level": level, "runs": by_run,
                     "min": min(v), "max": max(v), "range": max(v) - min(v)})
    return {"runs": sorted(runs), "seed_keys": list(seed_keys), "cells": rows}


def seed_spread_table(path: str) -> str:
    if not os.path.exists(path):
        return ""
    with open(path) as f:
        res = json.load(f)
    runs = res["runs"]
    if len(runs) < 2:
        return ""
    cells = sorted(res["cells"], key=lambda c: (c.get("specs", "oneshot") != "oneshot", c["modality"] != "video",
                                                c["method"], c["K"], LEVELS.index(c["level"])))
    ranges = [c["range"] for c in cells if len(c["runs"]) == len(runs)]
    full = [c for c in cells if len(c["runs"]) == len(runs)]
    top = sum(c["runs"].get("main") == c["max"] for c in full)
    out = ["## Seed spread (training seeds)", "",
           f"Every method of the main tables (the domain CLIP, skills, skill transfer and the baselines) retrained "
           f"with the training seeds ({', '.join(f'`{k}`' for k in res['seed_keys'])}) of each replicate, on the "
           f"same evaluation episodes (variants `seed<N>`, stage `seed_spread`, `{path}`); the tables' cells are the "
           f"*mean* column (with the two-level interval). Success rate in %. "
           f"Between-seed range over {len(runs)} runs: median {100 * sorted(ranges)[len(ranges) // 2]:.1f}, "
           f"largest {100 * max(ranges):.1f} points; the main run (seed 0) is the highest of the runs in {top} of "
           f"{len(full)} cells."
           if ranges else "", "",
           "| method | modality | K | level | " + " | ".join(runs) + " | mean | range |",
           "|---|---|---|---|" + "---:|" * (len(runs) + 2)]
    for c in cells:
        vals = " | ".join(f"{100 * c['runs'][r]:.1f}" if r in c["runs"] else "–" for r in runs)
        mean = 100 * sum(c["runs"].values()) / len(c["runs"])
        method = c["method"] + (" (`table:language_stationary`)" if c.get("specs") == "unseen_stationary" else "")
        out.append(f"| {method} | {c['modality']} | {c['K']} | {c['level']} | {vals} | {mean:.1f} | "
                   f"{100 * c['range']:.1f} |")
    return "\n".join(out) + "\n"
