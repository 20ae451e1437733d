"""The ``train_<variant>`` and ``evaluate_<variant>_<modality>`` stages of the baselines.

Training: every train episode of the index with its instruction and video (the frame
embeddings ``emb_cfg<c>.h5``) and the CLIP backbone of OnIS (``backbone.json``) for the
instruction embeddings -> ``results/baselines/<variant>.pt``.  Evaluation: the same
episodes, demonstrations and harness as OnIS (:mod:`onis.evaluate.stage`) ->
``results/eval/<variant>_<modality>.json`` (``<variant>`` already names the modality for the
single-modality variants, e.g. ``dt_language.json``).
"""
from __future__ import annotations

import logging
import time

import numpy as np
import torch

from onis.train import Selection, log_curves

from . import common
from .registry import baseline

log = logging.getLogger(__name__)


def run_train(cfg, name: str, inputs, out: str, threads: int, rec) -> dict:
    from onis.clip import load_backbone
    from onis.utils.seeding import derive_seed, setup_torch

    v = baseline(name)
    fam = v.impl
    t0 = time.time()
    seed = derive_seed(int(cfg.baselines.seed), "train", name)
    setup_torch(threads, seed)
    if not inputs.index or not inputs.backbone:
        raise SystemExit(f"train {name}: needs index.json, backbone.json and the emb_cfg<c>.h5 files")
    bb = load_backbone(inputs.backbone)
    ts = common.load_train_set(inputs.index, inputs.emb or {}, bb, prefixes=bool(cfg.baselines.prefixes),
                               video_tokens=int(cfg.baselines.video_tokens or 1),
                               pairing=str(cfg.baselines.video_pairing or "episode"))
    p = fam.params(cfg)
    batch, steps, lr = int(p.batch_size), int(p.steps), float(p.lr)
    torch.manual_seed(seed)
    model = fam.build(cfg, ts, v)
    model.video_tokens = ts.video_tokens   # how its policy embeds a video (saved in the checkpoint)
    b = cfg.baselines

    def on_score(step, score, best):
        log.info("%s: step %d, validation score %.3f (best %.3f at step %d)", name, step, score, *best)
        rec.log_metric(f"{name}_val_score", score, step=step)

    select = Selection((model,), steps, ema=float(b.ema), every=int(b.selection.every), on_score=on_score,
                       validate=rollout_validator(cfg, v, inputs) if b.selection.every else None,
                       converge_delta=b.selection.converge_delta, min_steps=b.selection.min_steps)
    curves = fam.train(model, ts, v, batch, steps, lr, seed, select=select, optimiser=fam.optimiser(cfg),
                       context_norm=bool(b.context_norm))
    selection = select.finish()
    common.save_checkpoint(out, fam.name, model, model.arch, variant=name, train_modality=v.train_modality,
                           backbone=ts.backbone, video_tokens=ts.video_tokens, seed=seed,
                           params=cfg.get(f"baselines.{fam.name}"),
                           curves=curves, selection=selection, train_instructions=ts.instructions)
    log_curves(rec, name, curves)
    k = max(1, len(curves["loss"]) // 20)
    stats = {"episodes": len(ts.states), "steps_data": int(sum(len(s) for s in ts.states)), "seed": seed,
             "seconds": time.time() - t0, "loss_first": curves["loss"][0],
             "loss_last": float(np.mean(curves["loss"][-k:])), "selected_step": selection.get("selected_step"),
             "val_score": max(selection["val_score"], default=None),
             "updates": selection["val_step"][-1] if select.converged else steps}
    log.info("%s: %s -> %s", name, stats, out)
    return stats


def rollout_validator(cfg, v, inputs):
    """``validate((model,)) -> score``: the baseline's own policy on the validation split
    (:func:`onis.evaluate.selection.validation_specs` with ``baselines.selection``), given the
    instruction or a validation demonstration's video (``val_demos``); the mean score over the
    modalities it is evaluated in (BC-Z: both)."""
    run = validation_rollouts(cfg, v, inputs, cfg.baselines.selection)

    def validate(snap) -> float:
        return float(np.mean([sum(r.score for r in res) / len(res) for res in run(snap[0]).values()]))

    return validate


def validation_rollouts(cfg, v, inputs, sel, tasks=None):
    """``run(model) -> {modality: [EpisodeResult]}``: the baseline's policy on the validation
    episodes of the ``RolloutSelection`` section ``sel`` (``tasks``: other train task ids) in each
    modality it is evaluated in (the environments built once)."""
    from onis.clip.text import TextEmbedder
    from onis.evaluate.agent import eval_demo_source
    from onis.evaluate.demos import Demonstrations
    from onis.evaluate.harness import EnvPool, evaluate
    from onis.evaluate.selection import validation_specs
    from onis.evaluate.stage import env_kwargs

    specs = validation_specs(cfg, sel, tasks)
    demos = Demonstrations(inputs.index, (inputs.emb or {}).get("val_demos"), kind="val_demos")
    text_embed = TextEmbedder(inputs.backbone)
    pool = EnvPool(env_kwargs(cfg))   # the validation's environments, built once

    def run(model) -> dict:
        return {modality: evaluate(v.impl.policy(model, modality, eval_demo_source(demos, modality), text_embed),
                                   specs, env_kwargs(cfg), batch=cfg.evaluation.batch, progress=False, pool=pool)
                for modality in v.modalities}

    return run


def load_baseline(name: str, path: str):
    v = baseline(name)
    model, ck = v.impl.load(path)
    if ck.get("variant") != name:
        raise ValueError(f"{path}: a checkpoint of {ck.get('variant')!r}, not {name!r}")
    return model, ck


def run_evaluate(cfg, name: str, modality: str, specs: str, inputs, out: str, threads: int, rec) -> dict:
    """``specs``: the episode set (``onis.evaluate.stage.SPEC_SETS``)."""
    from onis.clip.text import TextEmbedder
    from onis.evaluate.agent import eval_demo_source
    from onis.utils.errors import ModelNotTrained
    from onis.evaluate.demos import Demonstrations
    from onis.evaluate.stage import evaluate_policy, language_rewriter, log_stats, write_results
    from onis.utils.seeding import derive_seed, setup_torch

    v = baseline(name)
    if modality not in v.modalities:
        raise SystemExit(f"evaluate {name}: modality {modality!r} not one of {list(v.modalities)}")
    path = (inputs.baselines or {}).get(name)
    if not path:
        raise ModelNotTrained(f"evaluate {name}: results/baselines/{name}.pt not among the inputs")
    setup_torch(threads, derive_seed(int(cfg.evaluation.seed), "evaluate", name, modality))
    model, ck = load_baseline(name, path)
    text_embed = None
    if modality == "language":
        if not inputs.backbone:
            raise SystemExit(f"evaluate {name} language: needs backbone.json among the inputs")
        text_embed = TextEmbedder(inputs.backbone)
    demos = Demonstrations(inputs.index, (inputs.emb or {}).get("eval_demos"))
    rewrite = language_rewriter(cfg, modality, inputs)
    pol = v.impl.policy(model, modality, eval_demo_source(demos, modality, cfg.evaluation.instruction_variant, rewrite),
                          text_embed)
    results, thr = evaluate_policy(cfg, pol, specs=specs)
    demos.close()
    summary = write_results(out, cfg, v.method(modality), modality, results, thr,
                            {"baseline": name, "checkpoint_backbone": ck.get("backbone")}, specs)
    return log_stats(f"evaluate {name} {modality} ({specs})", results, summary, thr)
