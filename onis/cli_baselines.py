"""``onis`` subcommands of the baselines (group ``baselines``): BC-Z, DT, Multi-DT, SPiRL.

Inputs are positional and recognised by their pipeline file names
(``onis.skills.common.classify_inputs``): ``index.json``, ``backbone.json``,
``emb_cfg<c>.h5``, ``emb_eval_demos.h5``, ``<variant>.pt``.
"""

from __future__ import annotations

from onis.baselines import VARIANTS  # names only, no torch
from onis.cli import _stage, arg, command
from onis.cli_eval import _IN, _MOD, _SPECS

_BASE = arg("--baseline", required=True, choices=tuple(VARIANTS), help="baseline variant (onis.baselines.VARIANTS)")


@command("train-baseline", "train a baseline (BC-Z, V-/L-DT, Multi-DT, V-/L-SPiRL) on the train data",
         _BASE, arg("--out", required=True, help="checkpoint, e.g. results/baselines/bcz.pt"), _IN)
def cmd_train_baseline(args, cfg):
    from onis.baselines import stage

    return _stage(f"train_{args.baseline}", args, cfg, stage.run_train, args.baseline)


@command("evaluate-baseline", "one-shot imitation of the eval tasks by a trained baseline (same harness as OnIS)",
         _BASE, _MOD, _SPECS, arg("--out", required=True, help="results JSON, e.g. results/eval/bcz_video.json"), _IN)
def cmd_evaluate_baseline(args, cfg):
    from onis.baselines import VARIANTS, stage

    name = f"evaluate_{VARIANTS[args.baseline].eval_name}_{args.modality}"
    name = name if args.specs == "oneshot" else name.replace("evaluate_", "evaluate_unseen_", 1)
    return _stage(name, args, cfg, stage.run_evaluate, args.baseline, args.modality, args.specs)
