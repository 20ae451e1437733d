"""The "Seed spread" table of ``results/tables.md``: the S-OnIS / U-OnIS cells of Tables 1/2
for the main run and each training-seed replicate (``onis seeds`` -> ``results/seeds/spread.json``)."""
from __future__ import annotations

import json
import os

from onis.config import LEVELS


def seed_spread_table(path: str) -> str:
    if not os.path.exists(path):
        return ""
    with open(path) as f:
        res = json.load(f)
    runs = res["runs"]
    if len(runs) < 2:
        return ""
    cells = sorted(res["cells"], key=lambda c: (c["modality"] != "video", c["method"], c["K"], LEVELS.index(c["level"])))
    ranges = [c["range"] for c in cells if len(c["runs"]) == len(runs)]
    out = ["## Seed spread (training seeds)", "",
           f"The headline chain (domain CLIP -> skills -> transfer -> OnIS evaluation) retrained with the training "
           f"seeds ({', '.join(f'`{k}`' for k in res['seed_keys'])}) of each replicate, on the same evaluation "
           f"episodes (`onis seeds`, `{path}`); the main run is the tables' number. Success rate in %. "
           f"Between-seed range over {len(runs)} runs: median {100 * sorted(ranges)[len(ranges) // 2]:.1f}, "
           f"largest {100 * max(ranges):.1f} points." if ranges else "", "",
           "| method | modality | K | level | " + " | ".join(runs) + " | range |",
           "|---|---|---|---|" + "---:|" * (len(runs) + 1)]
    for c in cells:
        vals = " | ".join(f"{100 * c['runs'][r]:.1f}" if r in c["runs"] else "–" for r in runs)
        out.append(f"| {c['method']} | {c['modality']} | {c['K']} | {c['level']} | {vals} | {100 * c['range']:.1f} |")
    return "\n".join(out) + "\n"
