"""``onis`` subcommands of the baselines (group ``baselines``): BC-Z, DT, Multi-DT, SPiRL.

Inputs are named flags (``onis.cli.base.INPUTS``): ``--index``, ``--backbone``, ``--emb``,
``--checkpoint``.
"""

from __future__ import annotations

from onis.baselines.registry import BASELINES  # names only, no torch
from onis.cli.base import arg, command, inputs, run_stage
from onis.cli.evaluate import MODALITY, SPECS

_BASE = arg("--baseline", required=True, choices=tuple(BASELINES), help="baseline (onis.baselines.registry.BASELINES)")


@command("train-baseline", "train a baseline (BC-Z, V-/L-DT, Multi-DT, V-/L-SPiRL) on the train data",
         _BASE, *inputs("index", "backbone", "emb"), arg("--out", required=True, help="checkpoint, e.g. results/baselines/bcz.pt"))
def cmd_train_baseline(args, cfg):
    from onis.baselines import stage

    return run_stage(args, cfg, stage.run_train, args.baseline)


@command("evaluate-baseline", "one-shot imitation of the eval tasks by a trained baseline (same harness as OnIS)",
         _BASE, MODALITY, SPECS, *inputs("index", "emb", "backbone", "checkpoint"),
         arg("--out", required=True, help="results JSON, e.g. results/eval/bcz_video.json"))
def cmd_evaluate_baseline(args, cfg):
    from onis.baselines import stage

    return run_stage(args, cfg, stage.run_evaluate, args.baseline, args.modality, args.specs)
