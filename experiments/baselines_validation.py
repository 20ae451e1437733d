"""A trained baseline's closed-loop score on the VALIDATION split, per K and modality: the
TRAIN tasks, the validation seeds and the training dynamics
(:func:`onis.evaluate.selection.validation_specs`), language from the task's instruction,
video from the validation demonstrations (``val_demos``), each baseline through its own
policy (:func:`onis.baselines.stage.validation_rollouts`, the rollouts its training selects
by).  The eval tasks and eval demonstrations are never read: this is where the baselines'
training options are chosen.

    python experiments/baselines_validation.py --profile quick --baseline bcz \\
        --checkpoint results/baselines/bcz.pt --models results --K 1 2 4 --episodes 24
"""
from __future__ import annotations

import dataclasses
import os

import numpy as np

from _common import load_cfg, parse, parser, score_rows, write_result


def main(argv=None) -> int:
    ap = parser(__doc__, "baselines_validation")
    ap.add_argument("--baseline", required=True, help="a key of onis.baselines.registry.BASELINES")
    ap.add_argument("--checkpoint", required=True)
    ap.add_argument("--models", default="results", help="artifact root of the data (default results/)")
    ap.add_argument("--K", type=int, nargs="+", default=[1, 2, 4])
    ap.add_argument("--episodes", type=int, default=24, help="episodes per (K, modality)")
    ap.add_argument("--per-task", action="store_true", help="also the score per (modality, K, task)")
    ap.add_argument("--tasks", default=None, help="train task ids instead of the validation split's: "
                    "'all' or comma-separated ids")
    a = parse(ap, argv)
    from onis.baselines.registry import baseline
    from onis.baselines.stage import load_baseline, validation_rollouts
    from onis.stage_io import Inputs

    cfg = load_cfg(a)
    under = lambda p: os.path.join(a.models, p)  # noqa: E731
    inputs = Inputs(index=under("data/index.json"), backbone=under("clip/backbone.json"),
                    emb={"val_demos": under("clip/emb_val_demos.h5")})
    model, ck = load_baseline(a.baseline, a.checkpoint)
    sel = dataclasses.replace(cfg.baselines.selection, K=list(a.K), episodes=a.episodes)
    from onis.constants import task_set

    tasks = None if a.tasks is None else (list(task_set(cfg).train_ids) if a.tasks == "all"
                                          else [int(t) for t in a.tasks.split(",")])
    results = validation_rollouts(cfg, baseline(a.baseline), inputs, sel, tasks)(model)
    rows = [row for modality, res in results.items() for row in score_rows(modality, res, a.K)]
    per_task = [{"modality": m, "K": K, "task_id": t, "score": round(100 * float(np.mean(s)), 1), "episodes": len(s)}
                for m, res in results.items() for K in a.K for t in sorted({r.task_id for r in res})
                for s in [[r.score for r in res if r.K == K and r.task_id == t]] if s] if a.per_task else None
    if per_task:
        print(per_task, flush=True)
    write_result(a, {"baseline": a.baseline, "checkpoint": a.checkpoint, "selected_step": ck.get("selection", {})
                     .get("selected_step"), "val_curve": ck.get("selection", {}).get("val_score"), "rows": rows,
                     **({"per_task": per_task} if per_task else {})})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
