"""DART collection noise and the expert: does the scripted expert still complete the train tasks
when the AR(1) noise of std ``--noise`` (coefficient ``--rho``, default ``data.expert_noise_rho``)
is added to its EXECUTED arm action (``data.expert_noise``), and how far off the clean path do the
noisy rollouts go?  The train tasks x ``--configs`` with the datasets' own seeds
(``generate_data``'s episodes, without frames), no trained model.

``--variant NAME`` applies a pipeline variant's overrides (onis/variants.py, with its sizes for the
profile), e.g. ``long_horizon`` for the 10-subtask scene.

    python experiments/dart_expert_noise.py --profile quick --noise 0 0.1 0.2 0.3
    python experiments/dart_expert_noise.py --profile quick --variant long_horizon --configs 12 --tasks 8 \\
        --noise 0 0.1 0.2 --out results/experiments/dart_expert_noise_long_horizon.json
"""
from __future__ import annotations

import json
import time

import numpy as np

from _common import load_cfg, parse, parser, write_result


def main(argv=None) -> int:
    ap = parser(__doc__, "dart_expert_noise")
    ap.add_argument("--noise", type=float, nargs="+", default=[0.0, 0.1, 0.2, 0.3], help="data.expert_noise values")
    ap.add_argument("--rho", type=float, default=None, help="data.expert_noise_rho (default: the params')")
    ap.add_argument("--configs", type=int, nargs="+", default=None, help="config ids (default: data.config_ids)")
    ap.add_argument("--tasks", type=int, default=None, help="the first n train tasks (default: all)")
    ap.add_argument("--episodes", type=int, default=None, help="episodes per (task, config) (default: the profile's)")
    a = parse(ap, argv)

    import onis.envs as api
    from onis.constants import scene_of
    from onis.data import generate

    cfg = load_cfg(a)
    rho = cfg.data.expert_noise_rho if a.rho is None else a.rho
    dyn, tasks = generate.train_dynamics(cfg), generate.task_list(cfg)
    configs = a.configs if a.configs is not None else generate.config_ids(cfg)
    task_ids = generate.train_task_ids(cfg)[: a.tasks]
    n_eps = a.episodes if a.episodes is not None else cfg.data.episodes_per_task
    print("| noise | episodes | full-task success | subtasks done | mean steps | hand off the clean path (mean / p90, m) |")
    print("|---:|---:|---:|---:|---:|---:|")
    clean_paths: dict = {}
    rows = []
    for sigma in sorted(a.noise):
        t0 = time.time()
        full, done, frac, steps, off = [], [], [], [], []
        per_config = {}
        for c in configs:
            ok = []
            for tid in task_ids:
                for e in range(n_eps):
                    seed = generate.derive_seed(cfg.data.seed, "train", c, tid, e)
                    env = generate.make_env(api, cfg, tasks[tid], dyn[c], seed)
                    rec = generate.run_episode(env, api.Expert, seed, 1, render=False, noise=sigma, noise_rho=rho)
                    env.close()
                    full.append(rec.success), ok.append(rec.success)
                    done.append(rec.n_completed), frac.append(rec.n_completed / rec.K), steps.append(rec.T)
                    key = (c, tid, e)
                    if sigma == 0:
                        clean_paths[key] = rec.states[:, :3]
                    elif key in clean_paths:     # distance of each hand position to the clean path
                        P, Q = rec.states[:, :3], clean_paths[key]
                        d = np.sqrt(((P[:, None] - Q[None]) ** 2).sum(-1)).min(1)
                        off.extend(d.tolist())
            per_config[str(c)] = {"m": float(cfg.dynamics.train_m[c]), "full_task": round(float(np.mean(ok)), 4)}
        row = {"noise": sigma, "rho": rho, "episodes": len(full), "full_task": round(float(np.mean(full)), 4),
               "subtasks_done_mean": round(float(np.mean(done)), 3), "subtask_fraction": round(float(np.mean(frac)), 4),
               "mean_steps": round(float(np.mean(steps)), 1),
               "off_path_mean": round(float(np.mean(off)), 4) if off else None,
               "off_path_p90": round(float(np.percentile(off, 90)), 4) if off else None,
               "per_config": per_config, "seconds": round(time.time() - t0, 1)}
        rows.append(row)
        o = f"{row['off_path_mean']:.3f} / {row['off_path_p90']:.3f}" if off else "–"
        print(f"| {sigma} | {len(full)} | {100 * row['full_task']:.1f}% | {100 * row['subtask_fraction']:.1f}% "
              f"({row['subtasks_done_mean']:.2f} of {rec.K}) | {row['mean_steps']:.0f} | {o} |  ({row['seconds']:.0f} s)",
              flush=True)
    write_result(a, {"scene": scene_of(cfg),
                     "configs": list(configs), "task_ids": list(task_ids), "episodes_per_task": n_eps,
                     "rows": rows})
    print(json.dumps({r["noise"]: r["full_task"] for r in rows}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
