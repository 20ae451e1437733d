"""How many steps the real-world stand-in's prompt fine-tune takes (``domain_shift.finetune_steps``),
chosen on the VALIDATION split (the train tasks' val demos rendered in the shifted domain), never
on the eval demonstrations.

For each step count, theta_p is tuned (onis.skills.finetune.finetune, as ``onis finetune-prompt``)
on the first annotated episode rendered in the shifted domain (+ ``--noise``), then S-OnIS's per-step
skill accuracy is measured on the val demos rendered the same way (decoded as deployed:
``skills.s_onis.sequence``).  Needs a finished run's data, backbone and S-OnIS:

    python experiments/finetune_steps.py --profile quick --noise none --steps 0 200 500 1000 2000
"""
from __future__ import annotations

import json

import numpy as np

from _common import load_cfg, parse, parser, write_result


def main(argv=None) -> int:
    ap = parser(__doc__, "finetune_steps")
    ap.add_argument("--index", default="results/data/index.json")
    ap.add_argument("--backbone", default="results/clip/backbone.json")
    ap.add_argument("--s-onis", default="results/skills/s_onis.pt")
    ap.add_argument("--noise", default="none", help="video_noise.kind of the deployment domain")
    ap.add_argument("--steps", type=int, nargs="+", default=[0, 200, 500, 1000, 2000])
    ap.add_argument("--demos", type=int, default=16, help="val demos scored")
    a = parse(ap, argv)

    import h5py

    from onis.clip import load_backbone
    from onis.clip.embed import clip_window_embeddings, deployment_domain, deployment_frames
    from onis.data.index import DatasetIndex
    from onis.skills.finetune import finetune
    from onis.skills.s_onis import SOnIS
    from onis.skills.windows import ground_truth

    def config(**over):
        return load_cfg(a, {"domain_shift.kind": "shifted", "video_noise.kind": a.noise, **over})

    cfg = config()
    index = DatasetIndex(a.index)
    bb = load_backbone(a.backbone)
    enc = SOnIS.load(a.s_onis)
    names = enc.skill_names
    shift, noise = deployment_domain(cfg)
    val = []
    for ep in list(index.episodes(kind="val_demos"))[: a.demos]:
        with h5py.File(ep.path, "r") as f:
            g = f["data"][ep.key]
            frames, fi = deployment_frames(g, f"val/{ep.key}", shift, noise, cfg), g["frame_index"][()].astype(np.int32)
        phi = clip_window_embeddings(bb.encode_images(frames, batch=256), fi, ep.length, enc.H)
        gt = ground_truth(ep.load(["subtask_ids"])["subtask_ids"], ep.subtasks, names, "s_onis", enc.H)
        val.append((phi, gt))

    def accuracy(e) -> float:
        ok = sum(int((e.encode_video(phi, cfg.skills.s_onis.sequence, cfg.skills.s_onis.switch_penalty) == gt).sum())
                 for phi, gt in val)
        return round(ok / sum(len(gt) for _, gt in val), 4)

    rows = []
    for n in a.steps:
        if n == 0:
            rows.append({"steps": 0, "val_accuracy": accuracy(enc)})
        else:
            tuned, st = finetune(config(**{"domain_shift.finetune_steps": n}), enc, bb, index, seed=0)
            rows.append({"steps": n, "val_accuracy": accuracy(tuned),
                         "tune_demo_accuracy": round(float(st["accuracy_after"]), 4)})
        print(json.dumps(rows[-1]), flush=True)
    write_result(a, {"noise": a.noise, "val_demos": len(val), "rows": rows})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
