"""How far S-OnIS's skill labels of the train steps limit pi_tr: how many steps the labels name
another skill than the current subtask (and whether that skill comes later in the task -- ahead --
or earlier -- behind), and, with ``--train``, pi_tr's validation score (``skill_transfer.selection``)
trained on those labels against the same training on the TRUE labels (every step's current
subtask; the same data, seed and updates).

``--labels-out`` keeps the relabelled file: ``onis train-transfer --labels-s-onis`` reads it.
Needs a finished run's S-OnIS labels and data index (``--variant long_horizon`` with that chain's
files for the long-horizon scene):

    python experiments/true_skill_labels.py --profile quick --train
    python experiments/true_skill_labels.py --profile quick --variant long_horizon --train \\
        --labels results/variants/long_horizon/skills/labels_s_onis.h5 \\
        --index results/variants/long_horizon/data/index.json --out results/experiments/true_skill_labels_long_horizon.json
"""
from __future__ import annotations

import json
import os
import shutil
import tempfile

import numpy as np

from _common import load_cfg, parse, parser, write_result


def relabel(labels: str, index: str, out: str) -> dict:
    """Copy ``labels`` to ``out`` with every step's skill, skill_emb, done and skill_start
    rewritten from the dataset's subtask_ids; returns how the original labels were wrong."""
    import h5py

    from onis.data.index import DatasetIndex
    from onis.skills.windows import done_labels

    shutil.copy(labels, out)
    total = wrong = ahead = behind = 0
    with h5py.File(out, "r+") as f:
        names, S, w = json.loads(f.attrs["skill_names"]), f["skill_set"][()], int(f.attrs["done_window"])
        for ep in DatasetIndex(index):
            sid = ep.load(["subtask_ids"])["subtask_ids"].astype(np.int64)
            order = np.array([names.index(s) for s in ep.subtasks])
            g = order[sid]
            grp = f[f"data/cfg{ep.config_id}/{ep.key}"]
            old = grp["skill"][()].astype(np.int64)
            pos = {int(k): p for p, k in enumerate(order)}
            bad = old != g
            wrong += int(bad.sum())
            ahead += int(sum(pos.get(int(o), -1) > s for o, s in zip(old[bad], sid[bad])))
            behind += int(sum(0 <= pos.get(int(o), -1) < s for o, s in zip(old[bad], sid[bad])))
            total += len(g)
            grp["skill"][...] = g.astype(np.int16)
            grp["skill_emb"][...] = S[g].astype(np.float16)
            grp["done"][...] = done_labels(g, w).astype(np.uint8)
            change = np.concatenate([[True], g[1:] != g[:-1]])
            grp["skill_start"][...] = np.maximum.accumulate(np.where(change, np.arange(len(g)), 0)).astype(np.int32)
    return {"steps": total, "wrong": round(wrong / max(total, 1), 4), "ahead": round(ahead / max(total, 1), 4),
            "behind": round(behind / max(total, 1), 4)}


def validation_curve(cfg, index: str, labels: str, threads: int) -> dict:
    """Algorithm 1 on ``labels`` as the stage trains it (onis.dynamics.stage: the same seed and
    setup), selected by rollouts with the true skills."""
    from onis.dynamics.data import load_episodes
    from onis.dynamics.train import TransferConfig, train_transfer
    from onis.evaluate.selection import rollout_validator
    from onis.utils.seeding import derive_seed, setup_torch

    seed = derive_seed(cfg.skill_transfer.seed, "train_transfer", "s_onis")
    setup_torch(threads, seed)
    episodes, _ = load_episodes(index, labels)
    model = train_transfer(episodes, TransferConfig.from_config(cfg, seed), progress=False,
                           validate=rollout_validator(cfg, "s_onis", labels, index))
    h = model.history
    return {"val_step": h["val_step"], "val_score": [round(s, 3) for s in h["val_score"]],
            "selected_step": h.get("selected_step")}


def main(argv=None) -> int:
    ap = parser(__doc__, "true_skill_labels")
    ap.add_argument("--labels", default="results/skills/labels_s_onis.h5")
    ap.add_argument("--index", default="results/data/index.json")
    ap.add_argument("--labels-out", default=None, help="keep the relabelled file here (default: a temp file)")
    ap.add_argument("--train", action="store_true", help="train pi_tr on both label files (skill_transfer.*)")
    a = parse(ap, argv)
    cfg = load_cfg(a)
    tmp = None
    out = a.labels_out
    if out is None:
        tmp = tempfile.mkdtemp(prefix="onis-true-labels-")
        out = os.path.join(tmp, "labels_true.h5")
    try:
        result = {"labels": relabel(a.labels, a.index, out)}
        print(json.dumps(result["labels"]), flush=True)
        if a.train:
            result["steps"] = cfg.skill_transfer.steps
            for name, path in (("inferred", a.labels), ("true", out)):
                result[f"transfer_{name}"] = validation_curve(cfg, a.index, path, a.threads)
                print(name, json.dumps(result[f"transfer_{name}"]), flush=True)
    finally:
        if tmp:
            shutil.rmtree(tmp, ignore_errors=True)
    write_result(a, result)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
