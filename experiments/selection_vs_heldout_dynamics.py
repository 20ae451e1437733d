"""Does pi_tr's model selection pick a controller that carries its skills BEYOND the trained
dynamics, and does training longer help there?  The held-out protocol of experiments/_heldout.py
(Algorithm 1, true S-OnIS skills, the params' collection noise, trained on |m| <= ``--train-max``);
at every validation it records

* the in-range validation score the stage selects by (``skill_transfer.selection``: train tasks,
  validation seeds, m ~ U over the reduced range, b = 0), and a larger in-range score
  (``--val-episodes`` per K, other seeds) to see how much of the curve is sampling noise;
* the held-out score: the train tasks at fixed |m| in ``--test-m`` (both signs), an extrapolation
  gap like the tables' 0.3 -> 0.45.

    python experiments/selection_vs_heldout_dynamics.py --profile quick --steps 5000 --every 500 \\
        --set dynamics_encoder.vq=true [--seed 1] [--episodes-per-task 6]
"""
from __future__ import annotations

import json
import time

from _common import load_cfg, parse, parser, write_result
from _heldout import add_heldout_args, heldout_overrides, heldout_specs, train_with_true_skills, true_skill_score


def main(argv=None) -> int:
    ap = parser(__doc__, "selection_vs_heldout_dynamics")
    add_heldout_args(ap)
    ap.add_argument("--val-episodes", type=int, default=64, help="episodes per K of the larger in-range score")
    ap.add_argument("--episodes-per-task", type=int, default=None, help="data.episodes_per_task (default: the profile's)")
    a = parse(ap, argv)
    from onis.dynamics.train import TransferModel
    from onis.evaluate.selection import rollout_validator, true_skills, validation_specs

    over = heldout_overrides(a)
    if a.episodes_per_task is not None:
        over["data.episodes_per_task"] = a.episodes_per_task
    cfg = load_cfg(a, over)
    selector = rollout_validator(cfg, "s_onis", a.labels, a.index)
    skill_set, skill_of = true_skills(cfg, "s_onis", a.labels, a.index)
    big = load_cfg(a, {**over, "skill_transfer.selection.episodes": a.val_episodes,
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

    model = train_with_true_skills(cfg, a.s_onis, validate)
    for row, step in zip(curve, model.history["val_step"]):
        row["step"] = step
    write_result(a, {"train_m": list(cfg.dynamics.train_m), "seed": cfg.skill_transfer.seed,
                     "episodes_per_task": cfg.data.episodes_per_task, "val_episodes": a.val_episodes,
                     "heldout_episodes": a.episodes, "selected_step": model.history.get("selected_step"),
                     "curve": curve})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
