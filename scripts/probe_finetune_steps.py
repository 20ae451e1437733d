"""Probe: how many fine-tune steps the real-world stand-in's prompt fine-tune needs, chosen on the
VALIDATION split (the train tasks' val demos rendered in the shifted domain), never on the eval demos.

For each step count, theta_p is tuned (onis.skills.finetune.finetune, as `onis finetune-prompt`)
on the first annotated episode rendered in the shifted domain (+ the noise level), then S-OnIS's
per-step skill accuracy is measured on the val demos rendered the same way (decoded as deployed:
skills.s_onis.sequence).  Run from a finished run's directory (its results/):

    python scripts/probe_finetune_steps.py --profile quick --noise none --steps 0 200 500 1000 2000
"""
from __future__ import annotations

import argparse
import json

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--params", default="params.yaml")
    ap.add_argument("--profile", default="quick")
    ap.add_argument("--noise", default="none", help="video_noise.kind of the deployment domain")
    ap.add_argument("--steps", type=int, nargs="+", default=[0, 200, 500, 1000, 2000])
    ap.add_argument("--demos", type=int, default=16, help="val demos scored")
    args = ap.parse_args()

    import h5py
    import torch

    from onis.clip import load_backbone
    from onis.clip.embed import deployment_domain, deployment_frames
    from onis.config import load_config
    from onis.data.index import DatasetIndex
    from onis.skills import common
    from onis.skills.finetune import finetune
    from onis.skills.s_onis import SOnIS

    def config(**over):
        return load_config(args.params, profile=args.profile,
                           overrides={"domain_shift.kind": "shifted", "video_noise.kind": args.noise, **over})

    cfg = config()
    torch.set_num_threads(1)
    index = DatasetIndex("results/data/index.json")
    bb = load_backbone("results/clip/backbone.json")
    enc = SOnIS.load("results/skills/s_onis.pt")
    names = enc.skill_names
    shift, noise = deployment_domain(cfg)
    val = []
    for ep in list(index.episodes(kind="val_demos"))[: args.demos]:
        with h5py.File(ep.path, "r") as f:
            g = f["data"][ep.key]
            frames, fi = deployment_frames(g, f"val/{ep.key}", shift, noise, cfg), g["frame_index"][()].astype(np.int32)
        phi = common.clip_window_embeddings(bb.encode_images(frames, batch=256), fi, ep.length, enc.H)
        gt = common.ground_truth(ep.load(["subtask_ids"])["subtask_ids"], ep.subtasks, names, "s_onis", enc.H)
        val.append((phi, gt))

    def accuracy(e) -> float:
        ok = sum(int((e.encode_video(phi, cfg.skills.s_onis.sequence, cfg.skills.s_onis.switch_penalty) == gt).sum())
                 for phi, gt in val)
        return ok / sum(len(gt) for _, gt in val)

    rows = []
    for n in args.steps:
        if n == 0:
            rows.append({"steps": 0, "val_accuracy": accuracy(enc)})
        else:
            tuned, st = finetune(config(**{"domain_shift.finetune_steps": n}), enc, bb, index, seed=0)
            rows.append({"steps": n, "val_accuracy": accuracy(tuned), "tune_demo_accuracy": st["accuracy_after"]})
        print(json.dumps(rows[-1]), flush=True)


if __name__ == "__main__":
    main()
