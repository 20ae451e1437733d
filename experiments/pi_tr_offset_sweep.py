"""How a trained pi_tr's success depends on the offset m: the true-skill policy on the TRAIN tasks
(own seeds, b = 0) with m fixed per cell, in and beyond the trained range [-0.3, 0.3]; per m the
mean score and the dynamics codes psi_enc picks (with VQ a code index; -1 where h is continuous).
The eval tasks are never touched.  Needs a finished run's pi_tr, labels and data index:

    python experiments/pi_tr_offset_sweep.py --profile quick --m 0 0.15 0.3 0.375 0.45 --K 1
"""
from __future__ import annotations

import collections
import json

import numpy as np

from _common import load_cfg, parse, parser, write_result


def main(argv=None) -> int:
    ap = parser(__doc__, "pi_tr_offset_sweep")
    ap.add_argument("--transfer", nargs="+", default=["results/dynamics/transfer_s_onis.pt"])
    ap.add_argument("--labels", default="results/skills/labels_s_onis.h5")
    ap.add_argument("--index", default="results/data/index.json")
    ap.add_argument("--encoder", default="s_onis")
    ap.add_argument("--m", type=float, nargs="+", default=[0.0, 0.15, 0.3, 0.375, 0.45])
    ap.add_argument("--K", type=int, default=1)
    ap.add_argument("--episodes", type=int, default=32, help="episodes per (m, sign)")
    a = parse(ap, argv)
    import torch

    from onis.constants import TRAIN_TASK_IDS
    from onis.dynamics.train import load_model
    from onis.evaluate.harness import EpisodeSpec, evaluate
    from onis.evaluate.onis_policy import TrueSkillPolicy
    from onis.evaluate.selection import true_skills
    from onis.evaluate.stage import env_kwargs

    cfg = load_cfg(a)
    skill_set, skill_of = true_skills(cfg, a.encoder, a.labels, a.index)
    tasks = list(TRAIN_TASK_IDS)
    rng = np.random.default_rng(12345)
    models = []
    for path in a.transfer:
        model = load_model(torch.load(path, weights_only=False))
        row = {"model": path, "m": {}}
        for m in a.m:
            for sign in (1, -1) if m else (1,):
                specs = [EpisodeSpec(tasks[e % len(tasks)], a.K, "stationary", e, int(rng.integers(2**31 - 1)),
                                     sign * m, 0.0) for e in range(a.episodes)]
                pol = TrueSkillPolicy(model, skill_set, skill_of)
                res = evaluate(pol, specs, env_kwargs(cfg), batch=cfg.evaluation.batch, progress=False)
                codes = collections.Counter(int(c["dynamics_code"]) for tr in pol.trace for c in tr[5:])
                row["m"][f"{sign * m:+.3f}"] = {"score": round(float(np.mean([r.score for r in res])), 3),
                                                "codes": {str(k): v for k, v in codes.most_common(3)}}
                print(f"{path} m={sign * m:+.3f} {json.dumps(row['m'][f'{sign * m:+.3f}'])}", flush=True)
        models.append(row)
    write_result(a, {"K": a.K, "episodes": a.episodes, "models": models})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
