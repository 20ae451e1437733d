#!/usr/bin/env python
"""Evaluation throughput: env steps/s of the one-shot evaluation harness with a
trained OnIS agent (batched policy inference, environments in lockstep) relative to the
bare environment stepped in a plain loop with the SAME actions (recorded from the rollouts and
replayed on the same seeds: the same trajectories and physics), both in this process, on the
evaluation specs of the profile (the first ``--episodes`` of them).

    python benchmarks/bench_eval.py --profile quick --models results --episodes 32 [--batch 16]

Prints a JSON line: for the harness with a zero policy, with S-OnIS (language and video) and,
with ``--validation``, the rollouts of the model selections (pi_tr with the true skills on the
validation specs, as ``train_transfer`` validates; every baseline checkpoint under
``<models>/baselines`` with its own policy and the validation demonstrations, as its training
stage validates): each one's steps/s, its replay's, and their ratio (target >= 0.8).
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--profile", default="quick")
    ap.add_argument("--params", default=os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "params.yaml"))
    ap.add_argument("--models", default="results")
    ap.add_argument("--episodes", type=int, default=32)
    ap.add_argument("--batch", type=int, default=None)
    ap.add_argument("--encoder", default="s_onis", choices=("s_onis", "u_onis"))
    ap.add_argument("--validation", action="store_true", help="also the model selections' rollouts")
    ap.add_argument("--repeats", type=int, default=3, help="timed runs of each (the best is kept)")
    ap.add_argument("--out", default=None, help="also write the result here (JSON)")
    a = ap.parse_args(argv)

    import torch

    torch.set_num_threads(1)
    from onis.config import load_config
    from onis.envs import DynamicsParams, MultiStageMetaWorld
    from onis.evaluate.agent import OnISAgent, eval_demo_source
    from onis.evaluate.demos import Demonstrations
    from onis.evaluate.harness import BatchPolicy, EnvPool, evaluate
    from onis.evaluate.oracle import ZeroPolicy
    from onis.evaluate.stage import env_kwargs, specs_from_config

    cfg = load_config(a.params, profile=a.profile)
    batch = a.batch or int(cfg.evaluation.batch)
    specs = sorted(specs_from_config(cfg), key=lambda s: (s.K, s.task_id))[: a.episodes]
    kw = env_kwargs(cfg)
    r = a.models

    envs = {}

    def env_of(sp):   # built (and its arm pose settled by a first reset) before any clock starts
        if sp.subtasks not in envs:
            envs[sp.subtasks] = MultiStageMetaWorld(subtasks=sp.subtasks, **kw)
            envs[sp.subtasks].reset(seed=0)
        return envs[sp.subtasks]

    class Recorded(BatchPolicy):
        """The policy, with the actions it sends to each episode's env kept for the replay."""

        def __init__(self, policy):
            self.policy, self.actions = policy, {}

        def reset(self, envs_, specs_):
            self.specs = list(specs_)
            for sp in self.specs:
                self.actions[sp] = []
            self.policy.reset(envs_, specs_)

        def act(self, obs, infos, alive):
            a = np.asarray(self.policy.act(obs, infos, alive), np.float32)
            for k in np.flatnonzero(alive):
                self.actions[self.specs[k]].append(a[k])
            return a

    def bare(actions: dict):
        """The bare env replaying the recorded actions on the same episodes (the same trajectories:
        the same physics, contacts included, as the rollouts it is compared with)."""
        for sp in actions:
            env_of(sp)
        best = 0.0
        for _ in range(a.repeats):
            steps, t0 = 0, time.perf_counter()
            for sp, acts in actions.items():
                env = envs[sp.subtasks]
                env.reset(seed=sp.seed, options={"dynamics": DynamicsParams(m=sp.m, b=sp.b)})
                for x in acts:
                    env.step(x)
                steps += len(acts)
            best = max(best, steps / (time.perf_counter() - t0))
        return best

    def harness(name, policy, specs=specs):
        """Steps/s of the second of two runs (the first builds the pool's environments and whatever
        the policy builds on first use: the steady state of a stage's rollouts; the best of ``--repeats``), its mean score,
        and the bare env replaying its actions; ``out[name + ...]``."""
        pool = EnvPool(kw)
        evaluate(policy, specs, kw, batch=batch, progress=False, pool=pool)
        sps = 0.0
        for _ in range(a.repeats):   # the best of the repeats (this machine's timings vary by +-25%)
            rec = Recorded(policy)
            t0 = time.perf_counter()
            res = evaluate(rec, specs, kw, batch=batch, progress=False, pool=pool)
            sps = max(sps, sum(x.steps for x in res) / (time.perf_counter() - t0))
        base = bare(rec.actions)
        out[f"{name}_steps_per_s"], out[f"{name}_bare_steps_per_s"] = sps, base
        out[f"ratio_{name}_vs_bare"] = sps / base
        return float(np.mean([x.score for x in res]))

    agent = OnISAgent(a.encoder, f"{r}/dynamics/transfer_{a.encoder}.pt", evaluation=cfg.evaluation,
                      skills=cfg.skills, s_onis=f"{r}/skills/s_onis.pt", decoder=f"{r}/skills/decoder_s_onis.pt",
                      u_onis=f"{r}/skills/u_onis.pt", backbone=f"{r}/clip/backbone.json")
    demos = Demonstrations(f"{r}/data/index.json", f"{r}/clip/emb_eval_demos.h5")
    out = {"profile": a.profile, "episodes": len(specs), "batch": batch, "encoder": a.encoder}
    harness("harness_zero", ZeroPolicy())
    for mod in ("language", "video"):
        out[f"onis_{mod}_mean_score"] = harness(f"onis_{mod}", agent.policy(eval_demo_source(demos, mod)))
    if a.validation:
        import glob

        from onis.baselines import baseline
        from onis.baselines.stage import load_baseline
        from onis.clip.text import TextEmbedder
        from onis.dynamics.train import load_model
        from onis.evaluate.selection import validation_policy, validation_specs

        def rollouts(name, policy, vspecs):
            harness(name, policy, vspecs)

        vspecs = validation_specs(cfg)[: a.episodes]
        tr = load_model(torch.load(f"{r}/dynamics/transfer_{a.encoder}.pt", weights_only=False))
        make = validation_policy(cfg, a.encoder, f"{r}/skills/labels_{a.encoder}.h5", f"{r}/data/index.json",
                                 f"{r}/skills/u_onis.pt", f"{r}/clip/backbone.json")
        rollouts("validation_true_skill", make(tr), vspecs)
        bspecs = validation_specs(cfg, cfg.baselines.selection)[: a.episodes]
        vdemos = Demonstrations(f"{r}/data/index.json", f"{r}/clip/emb_val_demos.h5", kind="val_demos")
        text = TextEmbedder(f"{r}/clip/backbone.json")
        for path in sorted(glob.glob(f"{r}/baselines/*.pt")):
            name = os.path.basename(path)[:-3]
            v = baseline(name)
            model, _ = load_baseline(name, path)
            for mod in v.modalities:
                rollouts(f"validation_{name}_{mod}", v.impl.policy(model, mod, eval_demo_source(vdemos, mod), text),
                         bspecs)
    print(json.dumps({k: round(v, 3) if isinstance(v, float) else v for k, v in out.items()}))
    from _common import write_result

    write_result(a.out, "bench_eval", out, argv)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
