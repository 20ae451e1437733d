"""DART (issue 12 item 4): does the expert still complete the train tasks when Gaussian noise of
std ``--noise`` is added to its executed arm action (``data.expert_noise``), and how far off the
clean path do the noisy rollouts go?  Train tasks x configs, one episode each, no rendering.

    python scripts/probe_dart.py --profile quick --noise 0 0.1 0.2 0.3 --configs 0 6 12
"""
from __future__ import annotations

import argparse
import time

import numpy as np


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--profile", default="quick")
    ap.add_argument("--params", default="params.yaml")
    ap.add_argument("--noise", type=float, nargs="+", default=[0.0, 0.1, 0.2, 0.3])
    ap.add_argument("--configs", type=int, nargs="+", default=[0, 6, 12])
    ap.add_argument("--episodes", type=int, default=1, help="episodes per (task, config)")
    a = ap.parse_args(argv)

    import onis.envs as api
    from onis.config import load_config
    from onis.data import generate

    cfg = load_config(a.params, a.profile)
    dyn = generate.train_dynamics(cfg)
    tasks = generate.task_list(cfg)
    print(f"| noise | episodes | full-task success | subtasks done | mean steps | hand off the clean path (mean / p90, m) |")
    print("|---:|---:|---:|---:|---:|---:|")
    clean_paths: dict = {}
    for sigma in a.noise:
        t0 = time.time()
        full, frac, steps, off = [], [], [], []
        for c in a.configs:
            for tid in generate.train_task_ids(cfg):
                for e in range(a.episodes):
                    seed = generate.derive_seed(cfg.data.seed, "train", c, tid, e)
                    env = generate.make_env(api, cfg, tasks[tid], dyn[c], seed)
                    rec = generate.run_episode(env, api.Expert, seed, 1, render=False, noise=sigma)
                    env.close()
                    full.append(rec.success)
                    frac.append(rec.n_completed / rec.K)
                    steps.append(rec.T)
                    key = (c, tid, e)
                    if sigma == 0:
                        clean_paths[key] = rec.states[:, :3]
                    elif key in clean_paths:     # distance of each hand position to the clean path
                        P, Q = rec.states[:, :3], clean_paths[key]
                        d = np.sqrt(((P[:, None] - Q[None]) ** 2).sum(-1)).min(1)
                        off.extend(d.tolist())
        o = f"{np.mean(off):.3f} / {np.percentile(off, 90):.3f}" if off else "–"
        print(f"| {sigma} | {len(full)} | {100 * np.mean(full):.1f}% | {100 * np.mean(frac):.1f}% | {np.mean(steps):.0f} | {o} |"
              f"  ({time.time() - t0:.0f} s)", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
