"""Does U-OnIS gain from holding its skill code (issue 12 diagnosis)?  LISA's skill predictor,
which the paper cites for theta_l, picks a skill every H steps and holds it; ours re-infers the
code at every step.  This rolls out U-OnIS's language path on the VALIDATION split (train tasks,
validation seeds, training dynamics; never the eval tasks) with the code recomputed only every
``hold`` steps (1 = today's policy), with the trained pi_tr as it is (trained on per-step codes).

    python scripts/probe_u_onis_hold.py --transfer results/dynamics/transfer_u_onis.pt \\
        --u-onis results/skills/u_onis.pt --backbone results/clip/backbone.json --hold 1 5 10 20
"""
from __future__ import annotations

import argparse
import collections
import dataclasses
import json

import numpy as np


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--profile", default="quick")
    ap.add_argument("--params", default="params.yaml")
    ap.add_argument("--transfer", required=True)
    ap.add_argument("--u-onis", required=True)
    ap.add_argument("--backbone", required=True)
    ap.add_argument("--K", type=int, nargs="+", default=[1])
    ap.add_argument("--episodes", type=int, default=32)
    ap.add_argument("--hold", type=int, nargs="+", default=[1, 5, 10, 20])
    a = ap.parse_args(argv)
    import torch

    from onis.clip.text import TextEmbedder
    from onis.config import load_config
    from onis.data.instructions import episode_instruction
    from onis.dynamics.train import load_model
    from onis.evaluate.harness import evaluate
    from onis.evaluate.onis_policy import UOnISPolicy
    from onis.evaluate.selection import validation_specs
    from onis.evaluate.stage import env_kwargs
    from onis.skills import u_onis as umod

    torch.set_num_threads(1)
    cfg = load_config(a.params, a.profile)
    tr = load_model(torch.load(a.transfer, weights_only=False))
    model, ck = umod.load(a.u_onis)
    text = TextEmbedder(a.backbone, umod.instruction_texts(ck))
    sel = cfg.skill_transfer.selection
    specs = validation_specs(cfg, dataclasses.replace(sel, K=list(a.K), episodes=a.episodes))

    class Held(UOnISPolicy):
        def __init__(self, *args, hold=1, **kw):
            super().__init__(*args, **kw)
            self.hold = hold

        def reset(self, envs, specs_):
            super().reset(envs, specs_)
            self.t = np.zeros(len(envs), np.int64)
            self.code = np.zeros(len(envs), np.int64)

        def _skills(self, rows, s, infos):
            fresh = self._codes(rows, s)
            for j, r in enumerate(rows):
                if self.t[r] % self.hold == 0:
                    self.code[r] = fresh[j]
                self.t[r] += 1
            codes = self.code[rows]
            return self.codebook[torch.as_tensor(codes)], codes, [{} for _ in rows]

    for hold in a.hold:
        pol = Held(tr, model, lambda sp: ("language", text(episode_instruction(sp.subtasks))), hold=hold)
        res = evaluate(pol, specs, env_kwargs(cfg), batch=cfg.evaluation.batch, progress=False)
        by_k = collections.defaultdict(list)
        for r in res:
            by_k[r.K].append(r.score)
        print(json.dumps({"hold": hold, **{f"K{k}": round(float(np.mean(v)), 3) for k, v in sorted(by_k.items())},
                          "n": len(res)}), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
