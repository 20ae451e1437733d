#!/usr/bin/env python
"""Data-generation throughput vs the raw env loop, in one process.

    python benchmarks/bench_datagen.py --profile quick [--tasks 2] [--episodes 1] [--config-id 6]

Three loops over the same episodes (same seeds, same number of steps, same render stride):

1. ``raw env``      : env.reset(seed); env.step(the action loop 3 executed); env.render() every
                      ``frame_stride`` steps; nothing is kept.
2. ``raw + expert`` : the same with the expert computing its action at every step (what any
                      generator has to pay); the env still steps with the executed action.
3. ``generate``     : ``onis.data.generate.generate_config_dataset`` (expert, render,
                      deflate, HDF5 write, atomic rename).

All three loops include constructing one env per task.

Prints steps/s for each and the ratios generate / raw (target >= 0.8).  Loops 1 and 2 replay the
actions that loop 3 executed (``executed_actions``: with the collection noise ``data.expert_noise``;
the recorded ``actions`` where there is none), so all three run exactly the same trajectories.
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time

import h5py

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

from onis.data import generate  # noqa: E402


def _load_cfg(profile: str, params: str, overrides: dict):
    from onis.config import load_config

    return load_config(params, profile=profile, overrides=overrides)


def _raw_loop(api, cfg, specs, stride, actions, expert_too=False):
    """specs: list of (task_subtasks, dynamics, seed, env_seed); ``actions[i]`` the executed
    actions of episode i; ``expert_too``: the expert computes its action at every step as well.
    Returns (steps, seconds)."""
    steps = 0
    t_total = 0.0
    envs = {}
    for i, (subs, dyn, seed, env_seed) in enumerate(specs):
        t0 = time.perf_counter()
        if (subs, env_seed) not in envs:  # one env per task, as the generator does (timed)
            envs[(subs, env_seed)] = generate.make_env(api, cfg, subs, dyn, env_seed)
        env = envs[(subs, env_seed)]
        obs, info = env.reset(seed=seed)
        expert = api.Expert(env) if expert_too else None
        t = 0
        while True:
            if t % stride == 0:
                env.render()
            if expert is not None:
                expert.act(obs, info)
            obs, r, term, trunc, info = env.step(actions[i][t])
            t += 1
            if term or trunc:
                break
        t_total += time.perf_counter() - t0
        steps += t
    for env in envs.values():
        if hasattr(env, "close"):
            env.close()
    return steps, t_total


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[1])
    ap.add_argument("--profile", default="quick")
    ap.add_argument("--params", default=os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "params.yaml"))
    ap.add_argument("--tasks", type=int, default=2, help="number of train tasks")
    ap.add_argument("--episodes", type=int, default=1, help="episodes per task")
    ap.add_argument("--config-id", type=int, default=6)
    ap.add_argument("--render-size", type=int, default=None)
    ap.add_argument("--frame-stride", type=int, default=None)
    ap.add_argument("--repeat", type=int, default=1,
                    help="time each loop this many times and keep the best (noisy machines)")
    ap.add_argument("--out", default=None, help="also write the result here (JSON)")
    args = ap.parse_args(argv)

    import onis.envs as api

    over = {"data.episodes_per_task": args.episodes}
    if args.render_size:
        over["data.render_size"] = args.render_size
    if args.frame_stride:
        over["data.frame_stride"] = args.frame_stride
    tids = generate.train_task_ids(_load_cfg(args.profile, args.params, over), api)[: args.tasks]
    cfg = _load_cfg(args.profile, args.params, {**over, "data.task_ids": tids})
    stride = cfg.data.frame_stride
    os.environ.setdefault("ONIS_NO_PROGRESS", "1")

    # warm up (GL context, MuJoCo model compile, imports)
    wcfg = _load_cfg(args.profile, args.params, {**over, "data.task_ids": tids[:1], "data.episodes_per_task": 1})
    with tempfile.TemporaryDirectory() as tmp:
        generate.generate_config_dataset(wcfg, args.config_id, os.path.join(tmp, "w.h5"))

        out = os.path.join(tmp, "bench.h5")
        t_gen = float("inf")
        for _ in range(max(1, args.repeat)):
            t0 = time.perf_counter()
            info = generate.generate_config_dataset(cfg, args.config_id, out)
            t_gen = min(t_gen, time.perf_counter() - t0)
        size = os.path.getsize(out)
        actions, specs = [], []
        dyn = generate.train_dynamics(cfg, api)[args.config_id]
        tasks = generate.task_list(cfg, api)
        base = cfg.data.seed
        with h5py.File(out, "r") as f:
            n = int(f["data"].attrs["n_episodes"])
            for i in range(n):
                g = f[f"data/demo_{i}"]
                tid = int(g.attrs["task_id"])
                specs.append((tasks[tid], dyn, int(g.attrs["seed"]),
                              generate.derive_seed(base, "train", args.config_id, tid, -1)))
                actions.append(g["executed_actions"][()] if "executed_actions" in g else g["actions"][()])
    steps_gen = info["steps"]

    runs_raw = [_raw_loop(api, cfg, specs, stride, actions) for _ in range(max(1, args.repeat))]
    runs_exp = [_raw_loop(api, cfg, specs, stride, actions, expert_too=True) for _ in range(max(1, args.repeat))]
    steps_raw, t_raw = min(runs_raw, key=lambda r: r[1])
    steps_exp, t_exp = min(runs_exp, key=lambda r: r[1])
    res = {
        "profile": args.profile, "render_size": cfg.data.render_size, "frame_stride": stride,
        "episodes": info["episodes"], "repeat": args.repeat, "steps": steps_gen, "file_bytes": size,
        "generate_steps_per_s": steps_gen / t_gen,
        "raw_env_steps_per_s": steps_raw / t_raw,
        "raw_env_expert_steps_per_s": steps_exp / t_exp,
        "steps_match": steps_raw == steps_gen,
        "expert_steps_match": steps_exp == steps_gen,
    }
    res["ratio_vs_raw_env"] = res["generate_steps_per_s"] / res["raw_env_steps_per_s"]
    res["ratio_vs_raw_env_expert"] = (res["generate_steps_per_s"]
                                      / res["raw_env_expert_steps_per_s"])
    print(f"render {res['render_size']}px, stride {stride}, {res['episodes']} episodes, "
          f"{steps_gen} steps, file {size / 1e6:.1f} MB")
    print(f"  raw env (replayed actions): {res['raw_env_steps_per_s']:8.1f} steps/s"
          f"{'' if res['steps_match'] else '  (step count differs: env not deterministic?)'}")
    print(f"  raw env + expert          : {res['raw_env_expert_steps_per_s']:8.1f} steps/s")
    print(f"  generate (expert+write)   : {res['generate_steps_per_s']:8.1f} steps/s")
    ok = res["ratio_vs_raw_env_expert"] >= 0.8
    print(f"  ratio generate / raw env          = {res['ratio_vs_raw_env']:.2f}")
    print(f"  ratio generate / raw env + expert = {res['ratio_vs_raw_env_expert']:.2f} "
          f"(target >= 0.8: {'OK' if ok else 'BELOW'})")
    from _common import write_result

    write_result(args.out, "bench_datagen", res, argv)
    return 0


if __name__ == "__main__":
    sys.exit(main())
