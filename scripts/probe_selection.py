"""Does pi_tr's model selection pick a controller that carries its skills BEYOND the trained
dynamics (issue 12), and does training longer help there? Chosen without the eval dynamics, as
`probe_extrapolation.py`: Algorithm 1 (true S-OnIS skills, quick settings, the params' collection
noise) trains on the configs with |m| <= ``--train-max`` only; at every validation it records

* the in-range validation score the stage selects by (``skill_transfer.selection``: train tasks,
  validation seeds, m ~ U over the reduced range, b = 0), and a larger in-range score
  (``--val-episodes`` per K, other seeds) to see how much of the curve is sampling noise;
* the held-out score: the train tasks at fixed |m| in ``--test-m`` (held-out configs, both signs),
  an extrapolation gap like the tables' 0.3 -> 0.45.

    python scripts/probe_selection.py --s-onis results/skills/s_onis.pt \\
        --labels results/skills/labels_s_onis.h5 --index results/data/index.json \\
        --steps 5000 --every 500 --json probe_selection.json
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from probe_extrapolation import (add_heldout_args, heldout_overrides, heldout_specs, train_with_true_skills,
                                     true_skill_score)

    add_heldout_args(ap)
    ap.add_argument("--val-episodes", type=int, default=64, help="episodes per K of the larger in-range score")
    ap.add_argument("--episodes-per-task", type=int, default=None, help="data.episodes_per_task (default: the profile's)")
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    import torch

    from onis.config import load_config
    from onis.dynamics.train import TransferModel
    from onis.evaluate.selection import rollout_validator, true_skills, validation_specs

    torch.set_num_threads(1)
    over = heldout_overrides(a)
    train_m = over["dynamics.train_m"]
    if a.episodes_per_task is not None:
        over["data.episodes_per_task"] = a.episodes_per_task
    cfg = load_config(a.params, a.profile, overrides=over)
    selector = rollout_validator(cfg, "s_onis", a.labels, a.index)
    skill_set, skill_of = true_skills(cfg, "s_onis", a.labels, a.index)
    big = load_config(a.params, a.profile, overrides={**over, "skill_transfer.selection.episodes": a.val_episodes,
                                                       "evaluation.seed": cfg.evaluation.seed + 101})
    big_specs = validation_specs(big)
    held = heldout_specs(a.test_m, a.K, a.episodes)
    curve = []

    def score(model, specs):
        return true_skill_score(cfg, model, skill_set, skill_of, specs)

    def validate(model: TransferModel) -> float:
        t = time.time()
        s = selector(model)
        row = {"val": round(s, 3), "val_big": score(model, big_specs)}
        for (m, K), specs in held.items():
            row[f"|m|={m:g} K={K}"] = score(model, specs)
        row["seconds"] = round(time.time() - t)
        curve.append(row)
        print(json.dumps(row), flush=True)
        return s

    t0 = time.time()
    model = train_with_true_skills(cfg, a.s_onis, validate, t0)
    for row, step in zip(curve, model.history["val_step"]):
        row["step"] = step
    out = {"train_m": train_m, "seed": cfg.skill_transfer.seed, "episodes_per_task": cfg.data.episodes_per_task,
           "selected_step": model.history.get("selected_step"), "curve": curve, "seconds": round(time.time() - t0)}
    print(json.dumps(out), flush=True)
    if a.json:
        with open(a.json, "w") as f:
            json.dump(out, f, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
