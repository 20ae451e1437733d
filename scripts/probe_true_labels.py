"""Relabel a skill-labels file with the TRUE current subtask (issue 12: are the early S-OnIS labels
what limits pi_tr?).  Copies ``--labels`` to ``--out`` and rewrites every episode's skill,
skill_emb, done and skill_start from the dataset's subtask_ids; train pi_tr on both and compare
the validation scores (``skill_transfer.selection``):

    python scripts/probe_true_labels.py --labels results/skills/labels_s_onis.h5 --out /tmp/labels_true.h5
    onis train-transfer --encoder s_onis --index results/data/index.json --labels-s-onis /tmp/labels_true.h5 \\
        --out /tmp/transfer_true.pt --set skill_transfer.selection.every=500

Measured 2026-12-17 (quick, 2,500 steps): validation 0.875 (true) vs 0.648 (original labels);
8.2% of the original labels are not the current subtask, 94% of those the next one.
"""
from __future__ import annotations

import argparse
import json
import shutil

import numpy as np


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--labels", required=True)
    ap.add_argument("--index", default="results/data/index.json")
    ap.add_argument("--out", required=True)
    a = ap.parse_args(argv)
    import h5py

    from onis.data.index import DatasetIndex
    from onis.skills.common import done_labels

    shutil.copy(a.labels, a.out)
    wrong = total = 0
    with h5py.File(a.out, "r+") as f:
        names, S, w = json.loads(f.attrs["skill_names"]), f["skill_set"][()], int(f.attrs["done_window"])
        for ep in DatasetIndex(a.index):
            sid = ep.load(["subtask_ids"])["subtask_ids"].astype(np.int64)
            g = np.array([names.index(s) for s in ep.subtasks])[sid]
            grp = f[f"data/cfg{ep.config_id}/{ep.key}"]
            wrong += int((grp["skill"][()] != g).sum())
            total += len(g)
            grp["skill"][...] = g.astype(np.int16)
            grp["skill_emb"][...] = S[g].astype(np.float16)
            grp["done"][...] = done_labels(g, w).astype(np.uint8)
            change = np.concatenate([[True], g[1:] != g[:-1]])
            grp["skill_start"][...] = np.maximum.accumulate(np.where(change, np.arange(len(g)), 0)).astype(np.int32)
    print(f"relabelled {total} steps; {100 * wrong / max(total, 1):.1f}% had a label other than the current subtask")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
