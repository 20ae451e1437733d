"""When the skill decoder Phi_dec switches S-OnIS's skill (``evaluation.decoder_threshold``,
``.min_skill_steps``, ``.decoder_hold``), measured on the VALIDATION split (TRAIN tasks, validation
seeds, training dynamics; the eval tasks and eval demonstrations are never read).

S-OnIS is given the TRUE skill sequence of the task (the subtasks' z_L, so the skill encoder is
out of the picture) and switches with Phi_dec under each ``--rules`` entry; the ceiling (switched
by the environment's stage) is the reference.  For every subtask j it records when the policy
switched away from skill j relative to the step the environment reported j done: early (before
done: the subtask is abandoned), on time, late, never.  Needs a finished run's S-OnIS models:

    python experiments/decoder_switching.py --profile quick --K 4 --episodes 48 --ceiling \\
        --rules 0.5:10:1 0.5:10:8 0.4:10:10 0.3:10:10 0.3:10:12 0.3:10:14 0.2:10:14
"""
from __future__ import annotations

import collections
import dataclasses
import json

import numpy as np

from _common import load_cfg, parse, parser, write_result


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
    ap = parser(__doc__, "decoder_switching")
    ap.add_argument("--transfer", default="results/dynamics/transfer_s_onis.pt")
    ap.add_argument("--s-onis", default="results/skills/s_onis.pt")
    ap.add_argument("--decoder", default="results/skills/decoder_s_onis.pt")
    ap.add_argument("--labels", default="results/skills/labels_s_onis.h5")
    ap.add_argument("--index", default="results/data/index.json")
    ap.add_argument("--K", type=int, default=4)
    ap.add_argument("--episodes", type=int, default=48)
    ap.add_argument("--rules", nargs="+", default=["0.5:10:1", "0.3:10:12"],
                    help="THRESHOLD:MIN_STEPS:HOLD (evaluation.decoder_threshold, .min_skill_steps, .decoder_hold)")
    ap.add_argument("--ceiling", action="store_true", help="also the true-skill policy switched by the env")
    a = parse(ap, argv)
    import torch

    from onis.dynamics.train import load_model
    from onis.evaluate.harness import run_cell
    from onis.evaluate.onis_policy import OnISPolicy, TrueSkillPolicy
    from onis.evaluate.selection import true_skills, validation_specs
    from onis.evaluate.stage import env_kwargs
    from onis.skills import decoder as decmod
    from onis.skills.s_onis import SOnIS

    cfg = load_cfg(a)
    tr = load_model(torch.load(a.transfer, weights_only=False))
    enc = SOnIS.load(a.s_onis)
    dec, _ = decmod.load(a.decoder)
    skill_set, skill_of = true_skills(cfg, "s_onis", a.labels, a.index)
    sel = cfg.skill_transfer.selection
    specs = validation_specs(cfg, dataclasses.replace(sel, K=[a.K], episodes=a.episodes))[: a.episodes]
    kw = env_kwargs(cfg)
    rows = []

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
        row = {"rule": name, "episodes": len(scores), "score": round(float(np.mean(scores)), 3),
               "success": round(float(np.mean([s == 1 for s in scores])), 3),
               "completed": {str(k): v for k, v in sorted(comp.items())}}
        if timing:
            d = [(l - t) if (t is not None and l is not None) else None for _, t, l in timing]
            early_never_done = sum(1 for _, t, l in timing if l is not None and t is None)
            row["switch"] = {
                "early_before_done": sum(1 for x in d if x is not None and x < 0) + early_never_done,
                "never_done_never_left": sum(1 for _, t, l in timing if t is None and l is None),
                "done_never_left": sum(1 for _, t, l in timing if t is not None and l is None),
                "lag_median": float(np.median([x for x in d if x is not None])) if any(x is not None for x in d) else None,
                "lag_hist": {str(k): v for k, v in sorted(collections.Counter(
                    int(np.clip(x, -20, 20)) // 5 * 5 for x in d if x is not None).items())},
                "n": len(timing)}
        rows.append(row)
        print(json.dumps(row), flush=True)

    seq = lambda sp: [skill_of[s] for s in sp.subtasks]  # noqa: E731
    if a.ceiling:
        run(lambda: TrueSkillPolicy(tr, skill_set, skill_of), "ceiling")
    for rule in a.rules:
        th, ms, hold = rule.split(":")
        run(lambda: OnISPolicy(tr, dec, enc.z_L, seq, float(th), int(ms), int(hold)), rule)
    write_result(a, {"K": a.K, "rows": rows})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
