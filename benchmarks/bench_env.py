#!/usr/bin/env python
"""Benchmark of the multi-stage Meta-world environment and its rule-based expert.

Prints (and with --out writes as JSON):
  1. expert success over all 24 orders x 13 training configs x N seeds: full 4-stage
     completion rate, mean fraction of subtasks completed in order, mean steps per task;
  2. the same at each evaluation level (stationary, low, medium, high), m ~ U[-0.45, 0.45];
     with --no-comp also the expert *without* oracle compensation (what w_t does);
  3. speed: env steps/s without rendering and frames/s at 64 and 224 px, each as a ratio
     to a single-task Meta-world env (button-press-v3) measured in the same process.

Usage:  python benchmarks/bench_env.py [--seeds 3] [--workers 2] [--no-comp] [--out env.json]
        (--orders N, --configs I ..., --speed-steps, --speed-frames: a smaller run)
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from multiprocessing import get_context

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from onis.envs import (LEVELS, TASKS, TRAIN_M_VALUES, DynamicsParams,  # noqa: E402
                       MultiStageMetaWorld, sample_eval_dynamics)
from onis.envs.experts import run_expert  # noqa: E402


def _episodes(job):
    """Run the expert on one task for a list of (seed, dynamics) pairs."""
    task_id, runs, compensate = job
    env = MultiStageMetaWorld(subtasks=TASKS[task_id])
    out = []
    for seed, dyn in runs:
        _, infos = run_expert(env, seed, compensate, options={"dynamics": DynamicsParams(**dyn)})
        out.append((infos[-1]["n_completed"], env.K, env.t))
    return out


def _summarise(results):
    n = np.array([r[0] for r in results]); k = np.array([r[1] for r in results])
    steps = np.array([r[2] for r in results])
    return {"episodes": int(len(n)), "full_completion": float(np.mean(n == k)),
            "subtask_rate": float(np.mean(n / k)), "mean_steps": float(steps.mean())}


def success_tables(seeds, workers, no_comp, orders=None, configs=None):
    """Expert success per training config and per evaluation level, on the first ``orders`` of
    the 24 orders (all by default) and the training configs ``configs`` (indices; all by default)."""
    pool = get_context("spawn").Pool(workers) if workers > 1 else None
    mapper = pool.map if pool else map
    task_ids = list(range(len(TASKS)))[:orders]
    configs = list(range(len(TRAIN_M_VALUES))) if configs is None else list(configs)
    train = {}
    jobs = [(tid, [(1000 * ci + s, {"m": TRAIN_M_VALUES[ci], "b": 0.0}) for s in range(seeds)], True)
            for ci in configs for tid in task_ids]
    res = list(mapper(_episodes, jobs))
    for ci in configs:
        m = TRAIN_M_VALUES[ci]
        rows = [r for j, rr in zip(jobs, res) if j[1][0][1]["m"] == m for r in rr]
        train[f"{m:+.2f}"] = _summarise(rows)
    levels = {}
    for comp in ([True, False] if no_comp else [True]):
        for level in LEVELS:
            rng = np.random.default_rng(12345)
            jobs = []
            for tid in task_ids:
                runs = []
                for s in range(seeds):
                    d = sample_eval_dynamics(level, rng)
                    runs.append((50_000 + 100 * tid + s, {"m": d.m, "b": d.b}))
                jobs.append((tid, runs, comp))
            rows = [r for rr in mapper(_episodes, jobs) for r in rr]
            levels[level if comp else f"{level} (no compensation)"] = _summarise(rows)
    if pool:
        pool.close()
    return train, levels


def _best_rate(fn, n, repeats=3):
    best = 0.0
    for _ in range(repeats):
        t = time.perf_counter()
        fn(n)
        best = max(best, n / (time.perf_counter() - t))
    return best


def speed(steps=3000, frames=150):
    import gymnasium as gym
    import metaworld  # noqa: F401  (registers Meta-World/MT1)

    rng = np.random.default_rng(0)
    acts = rng.uniform(-1, 1, size=(steps, 4)).astype(np.float32)
    out = {}

    ours = MultiStageMetaWorld(subtasks=TASKS[0], max_steps=10**9)
    ours.reset(seed=0)

    def step_ours(n):
        for i in range(n):
            ours.step(acts[i % steps])

    wrapped = gym.make("Meta-World/MT1", env_name="button-press-v3", seed=0)
    wrapped.reset(seed=0)                  # sets the task; then step the raw env, no wrappers
    single = wrapped.unwrapped
    single.max_path_length = 10**9

    def step_single(n):
        for i in range(n):
            single.step(acts[i % steps])

    r_ours, r_single = _best_rate(step_ours, steps), _best_rate(step_single, steps)
    out["steps_per_s"] = {"ours": r_ours, "metaworld_single": r_single, "ratio": r_ours / r_single}

    for size in (64, 224):
        # one renderer alive at a time: EGL contexts of two renderers interfere with timing
        env = MultiStageMetaWorld(subtasks=TASKS[0], render_size=size, max_steps=10**9)
        env.reset(seed=0)
        assert env.render().std() > 10, "blank frame"

        def render_ours(n):
            for i in range(n):
                env.step(acts[i % steps])
                env.render()

        fo = _best_rate(render_ours, frames, repeats=2)
        env.close()

        ref_w = gym.make("Meta-World/MT1", env_name="button-press-v3", seed=0, render_mode="rgb_array",
                         width=size, height=size, camera_name="corner")
        ref_w.reset(seed=0)
        ref = ref_w.unwrapped
        ref.max_path_length = 10**9
        assert ref.render().std() > 10, "blank frame"

        def render_ref(n):
            for i in range(n):
                ref.step(acts[i % steps])
                ref.render()

        fr = _best_rate(render_ref, max(10, frames // 10), repeats=2)
        ref_w.close()
        out[f"frames_per_s_{size}"] = {"ours": fo, "metaworld_single": fr, "ratio": fo / fr}
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--no-comp", action="store_true", help="also run the expert without compensation")
    ap.add_argument("--skip-success", action="store_true")
    ap.add_argument("--orders", type=int, default=None, help="the first n of the 24 orders (default: all)")
    ap.add_argument("--configs", type=int, nargs="+", default=None, help="training config indices (default: all 13)")
    ap.add_argument("--speed-steps", type=int, default=3000, help="env steps per speed measurement")
    ap.add_argument("--speed-frames", type=int, default=150, help="rendered frames per speed measurement")
    ap.add_argument("--out", default=None, help="also write the result here (JSON)")
    args = ap.parse_args(argv)

    report = {"backend": os.environ.get("MUJOCO_GL")}
    if not args.skip_success:
        t = time.time()
        train, levels = success_tables(args.seeds, args.workers, args.no_comp, args.orders, args.configs)
        report.update(train=train, levels=levels, success_wall_s=time.time() - t)
        print(f"Expert, {args.orders or len(TASKS)} orders x {args.seeds} seeds per row")
        print("| config | episodes | full completion | subtasks in order | mean steps |")
        print("|---|---|---|---|---|")
        for name, r in list(train.items()) + list(levels.items()):
            label = f"m = {name}" if name in train else name
            print(f"| {label} | {r['episodes']} | {100 * r['full_completion']:.1f}% | "
                  f"{100 * r['subtask_rate']:.1f}% | {r['mean_steps']:.0f} |")
    sp = speed(args.speed_steps, args.speed_frames)
    report["speed"] = sp
    print("\n| speed | ours | single-task Meta-world | ratio |\n|---|---|---|---|")
    for k, v in sp.items():
        print(f"| {k} | {v['ours']:.0f} | {v['metaworld_single']:.0f} | {v['ratio']:.2f}x |")
    print(f"(GL backend: {report['backend']}; the single-task env renders with Meta-world's default "
          "shadows and multisampling, ours with both off)")
    from _common import write_result

    write_result(args.out, "bench_env", report, argv)


if __name__ == "__main__":
    main()
