"""How pi_tr's success depends on |m| (issue 12 diagnosis): the true-skill policy on the
TRAIN tasks (validation seeds, b = 0) with m fixed per cell, in and beyond the trained range
[-0.3, 0.3]; prints success per m and the dynamics codes the encoder picks (with VQ, a code
maps to the median training m of its steps).  The eval tasks are never touched.

    python scripts/probe_unseen_m.py --transfer results/dynamics/transfer_s_onis.pt \\
        --labels results/skills/labels_s_onis.h5 --index results/data/index.json
"""
from __future__ import annotations

import argparse
import collections
import json

import numpy as np


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--profile", default="quick")
    ap.add_argument("--params", default="params.yaml")
    ap.add_argument("--transfer", nargs="+", required=True)
    ap.add_argument("--labels", required=True)
    ap.add_argument("--index", required=True)
    ap.add_argument("--encoder", default="s_onis")
    ap.add_argument("--m", type=float, nargs="+", default=[0.0, 0.15, 0.3, 0.375, 0.45])
    ap.add_argument("--K", type=int, default=1)
    ap.add_argument("--episodes", type=int, default=32)
    a = ap.parse_args(argv)
    import torch

    from onis.config import load_config
    from onis.constants import TRAIN_TASK_IDS
    from onis.dynamics.train import load_model
    from onis.evaluate.harness import EpisodeSpec, evaluate
    from onis.evaluate.onis_policy import TrueSkillPolicy
    from onis.evaluate.selection import true_skills
    from onis.evaluate.stage import env_kwargs

    torch.set_num_threads(1)
    cfg = load_config(a.params, a.profile)
    skill_set, skill_of = true_skills(cfg, a.encoder, a.labels, a.index)
    tasks = list(TRAIN_TASK_IDS)
    rng = np.random.default_rng(12345)
    for path in a.transfer:
        model = load_model(torch.load(path, weights_only=False))
        row = {"model": path}
        for m in a.m:
            for sign in (1, -1) if m else (1,):
                specs = [EpisodeSpec(tasks[e % len(tasks)], a.K, "stationary", e, int(rng.integers(2**31 - 1)),
                                     sign * m, 0.0) for e in range(a.episodes)]
                pol = TrueSkillPolicy(model, skill_set, skill_of)
                res = evaluate(pol, specs, env_kwargs(cfg), batch=cfg.evaluation.batch, progress=False)
                codes = collections.Counter(c["dynamics_code"] for tr in pol.trace for c in tr[5:])
                row[f"{sign * m:+.3f}"] = {"score": round(float(np.mean([r.score for r in res])), 3),
                                           "codes": dict(codes.most_common(3))}
                print(f"{path} m={sign * m:+.3f} score={row[f'{sign * m:+.3f}']['score']} codes={codes.most_common(3)}",
                      flush=True)
        print(json.dumps(row))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
