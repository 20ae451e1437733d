"""DART vs clean data for pi_tr (issue 12 item 4): generate the quick train episodes in memory
(no frames) with ``data.expert_noise`` = each ``--noise``, give every step the TRUE current
subtask's skill embedding (z_L of an S-OnIS checkpoint), train Algorithm 1 with the quick
settings (EMA, rollout selection on the validation split) and print the validation scores.
The eval tasks are never touched.

    python scripts/probe_dart_bc.py --noise 0 0.1 --s-onis results/skills/s_onis.pt \\
        --labels results/skills/labels_s_onis.h5 --index results/data/index.json --every 500
"""
from __future__ import annotations

import argparse
import json
import time

import numpy as np


def episodes(cfg, sigma: float, z_L: np.ndarray, names: list, rho: float = 0.0):
    import onis.envs as api
    from onis.data import generate
    from onis.dynamics.train import Episode

    dyn, tasks, out = generate.train_dynamics(cfg), generate.task_list(cfg), []
    for c in generate.config_ids(cfg):
        for tid in generate.train_task_ids(cfg):
            for e in range(cfg.data.episodes_per_task):
                seed = generate.derive_seed(cfg.data.seed, "train", c, tid, e)
                env = generate.make_env(api, cfg, tasks[tid], dyn[c], seed)
                rec = generate.run_episode(env, api.Expert, seed, 1, render=False, noise=sigma, noise_rho=rho)
                env.close()
                g = np.array([names.index(s) for s in tasks[tid]])[rec.subtask_ids.astype(np.int64)]
                out.append(Episode(rec.states.astype(np.float32), rec.actions.astype(np.float32), z_L[g],
                                   rec.executed.astype(np.float32)))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--profile", default="quick")
    ap.add_argument("--params", default="params.yaml")
    ap.add_argument("--noise", type=float, nargs="+", default=[0.0, 0.1])
    ap.add_argument("--s-onis", required=True)
    ap.add_argument("--labels", required=True, help="an S-OnIS labels file (its skill set = the true skills)")
    ap.add_argument("--index", required=True)
    ap.add_argument("--every", type=int, default=500)
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    import torch

    from onis.config import load_config
    from onis.dynamics.train import TransferConfig, train_transfer
    from onis.evaluate.selection import rollout_validator
    from onis.skills.s_onis import SOnIS
    from onis.utils.seeding import derive_seed

    torch.set_num_threads(1)
    cfg = load_config(a.params, a.profile, overrides={"skill_transfer.selection.every": a.every})
    enc = SOnIS.load(a.s_onis)
    validate = rollout_validator(cfg, "s_onis", a.labels, a.index)
    rows = []
    for sigma in a.noise:
        t0 = time.time()
        eps = episodes(cfg, sigma, enc.z_L.astype(np.float32), list(enc.skill_names))
        t1 = time.time()
        tc = TransferConfig.from_config(cfg, seed=derive_seed(cfg.skill_transfer.seed, "train_transfer", "s_onis"))
        model = train_transfer(eps, tc, progress=False, validate=validate)
        h = model.history
        rows.append({"noise": sigma, "episodes": len(eps), "steps": int(sum(len(e.states) for e in eps)),
                     "val_step": h["val_step"], "val_score": h["val_score"], "selected_step": h.get("selected_step"),
                     "gen_s": t1 - t0, "train_s": time.time() - t1})
        print(json.dumps(rows[-1]), flush=True)
    if a.json:
        with open(a.json, "w") as f:
            json.dump(rows, f, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
