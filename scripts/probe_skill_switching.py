"""Where S-OnIS loses subtasks at K >= 2 (issue 12 diagnosis): the skill decoder's switching,
measured on the VALIDATION split (TRAIN tasks, validation seeds, training dynamics; the eval
tasks and eval demonstrations are never read).

S-OnIS is given the TRUE skill sequence of the task (the subtasks' z_L, so the skill encoder is
out of the picture) and switches with Phi_dec under each threshold / min_steps / hold; the
ceiling (switched by the environment's stage) is the reference.  For every subtask j it
reports when the policy switched away from skill j relative to the step the environment
reported j done: early (before done: the subtask is abandoned), on time, late, never.

    python scripts/probe_skill_switching.py --transfer results/dynamics/transfer_s_onis.pt \\
        --s-onis results/skills/s_onis.pt --decoder results/skills/decoder_s_onis.pt \\
        --labels results/skills/labels_s_onis.h5 --index results/data/index.json
"""
from __future__ import annotations

import argparse
import collections
import dataclasses
import json

import numpy as np


def switch_stats(trace: list[dict], K: int) -> list[tuple[int, int | None, int | None]]:
    """Per subtask j < K-1: (j, step the env reported j done or None, step the policy left skill j or None)."""
    stage = np.array([c["stage"] for c in trace])
    k = np.array([c["k"] for c in trace])
    out = []
    for j in range(K - 1):
        done = np.flatnonzero(stage > j)
        left = np.flatnonzero(k > j)
        out.append((j, int(done[0]) if len(done) else None, int(left[0]) if len(left) else None))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--profile", default="quick")
    ap.add_argument("--params", default="params.yaml")
    ap.add_argument("--transfer", required=True)
    ap.add_argument("--s-onis", required=True)
    ap.add_argument("--decoder", required=True)
    ap.add_argument("--labels", required=True)
    ap.add_argument("--index", required=True)
    ap.add_argument("--K", type=int, default=4)
    ap.add_argument("--episodes", type=int, default=32)
    ap.add_argument("--rules", nargs="+", default=["0.5:10:1"],
                    help="THRESHOLD:MIN_STEPS:HOLD (evaluation.decoder_threshold, .min_skill_steps, .decoder_hold)")
    ap.add_argument("--ceiling", action="store_true")
    a = ap.parse_args(argv)
    import torch

    from onis.config import load_config
    from onis.dynamics.train import load_model
    from onis.evaluate.harness import run_cell
    from onis.evaluate.onis_policy import OnISPolicy, TrueSkillPolicy
    from onis.evaluate.selection import true_skills, validation_specs
    from onis.evaluate.stage import env_kwargs
    from onis.skills import decoder as decmod
    from onis.skills.s_onis import SOnIS

    torch.set_num_threads(1)
    cfg = load_config(a.params, a.profile)
    tr = load_model(torch.load(a.transfer, weights_only=False))
    enc = SOnIS.load(a.s_onis)
    dec, _ = decmod.load(a.decoder)
    skill_set, skill_of = true_skills(cfg, "s_onis", a.labels, a.index)
    sel = cfg.skill_transfer.selection
    specs = validation_specs(cfg, dataclasses.replace(sel, K=[a.K], episodes=a.episodes))[: a.episodes]
    kw = env_kwargs(cfg)

    def run(make, name):
        scores, comp, timing = [], collections.Counter(), []
        B = cfg.evaluation.batch
        for i in range(0, len(specs), B):
            chunk = specs[i:i + B]
            pol = make()
            res = run_cell(pol, chunk, kw)
            scores += [r.score for r in res]
            comp.update(r.completed for r in res)
            if isinstance(pol, OnISPolicy):
                for tr_, sp in zip(pol.trace, chunk):
                    timing += switch_stats(tr_, sp.K)
        row = {"rule": name, "score": round(float(np.mean(scores)), 3),
               "success": round(float(np.mean([s == 1 for s in scores])), 3),
               "completed": dict(sorted(comp.items()))}
        if timing:
            d = [(l - t) if (t is not None and l is not None) else None for _, t, l in timing]
            early_never_done = sum(1 for _, t, l in timing if l is not None and t is None)
            row["switch"] = {
                "early_before_done": sum(1 for x in d if x is not None and x < 0) + early_never_done,
                "never_done_never_left": sum(1 for _, t, l in timing if t is None and l is None),
                "done_never_left": sum(1 for _, t, l in timing if t is not None and l is None),
                "lag_median": float(np.median([x for x in d if x is not None])) if any(x is not None for x in d) else None,
                "lag_hist": dict(collections.Counter(int(np.clip(x, -20, 20)) // 5 * 5 for x in d if x is not None)),
                "n": len(timing)}
        print(json.dumps(row), flush=True)

    seq = lambda sp: [skill_of[s] for s in sp.subtasks]  # noqa: E731
    if a.ceiling:
        run(lambda: TrueSkillPolicy(tr, skill_set, skill_of), "ceiling")
    for rule in a.rules:
        th, ms, hold = rule.split(":")
        run(lambda: OnISPolicy(tr, dec, enc.z_L, seq, float(th), int(ms), int(hold)), rule)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
