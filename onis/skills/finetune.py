"""The "w/ fine-tune" rows of ``tbl: realworld_noisy_finetune``: S-OnIS's prompt theta_p tuned,
from its trained value, on ONE annotated demonstration in the deployment domain (the paper: "a
single real-world demonstration with subtask-level instructions ... tuning the language prompt
of the semantic skill sequence encoder").

The demonstration: the first ``domain_shift.finetune_episodes`` annotated episodes (train tasks,
never an eval task or an eval demonstration), rendered as the eval demonstrations are deployed --
re-rendered in the ``domain_shift`` domain (:func:`onis.data.replay.replay_frames`) and corrupted
by ``video_noise`` -- embedded by the backbone, paired with their subtask instructions as
``loss:prompt`` pairs them (:func:`onis.skills.s_onis.annotated_pairs`), and theta_p takes
``domain_shift.finetune_steps`` Adam steps of ``loss:prompt`` on them.

The tuned prompt only *recognises* skills: its prompted embeddings become the checkpoint's
``z_match`` (``SOnIS.scores``, the video path's argmax), while ``z_L`` -- the skills pi_tr and
Phi_dec were trained with -- stays the trained one, so a recognised skill is handed to pi_tr as
the embedding it knows.
"""
from __future__ import annotations

import logging
import time

import numpy as np
import torch

from onis.clip import load_backbone
from onis.stage_io import Inputs
from onis.utils.seeding import setup_torch
from onis.skills.s_onis import SOnIS, _fit_prompt, annotated_episodes, annotated_pairs

log = logging.getLogger(__name__)


class _FrameEmbeddings:
    """``onis.clip.embed.Embeddings``' ``frames(key)`` over embeddings computed in memory."""

    def __init__(self, frames: dict):
        self._frames = frames

    def frames(self, key: str):
        return self._frames[key]


def finetune(cfg, enc: SOnIS, backbone, index, seed: int) -> tuple[SOnIS, dict]:
    """(the fine-tuned encoder, stats): theta_p tuned on the deployment-domain demonstration(s)."""
    import h5py

    from onis.clip.embed import deployment_domain, deployment_frames
    from onis.clip.prompt import PromptLearner

    if enc.theta_p is None:
        raise ValueError("this S-OnIS checkpoint has no theta_p to fine-tune")
    ds, p = cfg.domain_shift, cfg.skills.s_onis
    eps = annotated_episodes(index, int(ds.finetune_episodes))
    shift, noise = deployment_domain(cfg)
    emb = {}
    for ep in eps:
        with h5py.File(ep.path, "r") as f:
            g = f["data"][ep.key]
            frames = deployment_frames(g, f"annotated/{ep.key}", shift, noise, cfg)
            fi = g["frame_index"][()].astype(np.int32)
        emb[ep.key] = (backbone.encode_images(frames, batch=int(cfg.clip.embed_batch)), fi)
    X, Y = annotated_pairs(index, _FrameEmbeddings(emb), enc.skill_names, enc.H, str(p.label_at),
                           int(ds.finetune_episodes))
    before = float((enc.encode_video(X) == Y).mean())
    torch.manual_seed(seed)
    pl = PromptLearner(backbone, enc.instructions, init=enc.theta_p)
    curves = _fit_prompt(pl, X, Y, batch=int(p.batch_size), steps=int(ds.finetune_steps), lr=float(ds.finetune_lr),
                         alpha=float(p.contrastive_alpha), seed=seed, desc="prompt fine-tune")
    with torch.no_grad():
        z = pl().detach().float().cpu().numpy()
    tuned = SOnIS(z_L=enc.z_L, skill_names=enc.skill_names, instructions=enc.instructions, H=enc.H,
                  backbone=enc.backbone, train_accuracy=enc.train_accuracy, probe_accuracy=enc.probe_accuracy,
                  theta_p=pl.ctx.detach().clone(), z_match=z)
    after = float((tuned.encode_video(X) == Y).mean())
    stats = {"episodes": [e.key for e in eps], "pairs": int(len(Y)), "accuracy_before": before,
             "accuracy_after": after, "steps": int(ds.finetune_steps), "domain_shift": str(ds.kind),
             "video_noise": str(cfg.video_noise.kind), "loss_first": curves["loss"][0], "loss_last": curves["loss"][-1]}
    return tuned, {**stats, "curves": curves}


def run_stage(cfg, inputs: "Inputs", out: str, threads: int, rec) -> dict:
    """The ``finetune_prompt`` stage (``onis finetune-prompt``): the fine-tuned S-OnIS checkpoint."""
    from onis.data.index import DatasetIndex
    from onis.train import log_curves, save_checkpoint
    from onis.utils.device import current as current_device
    from onis.utils.seeding import derive_seed

    t0 = time.time()
    seed = derive_seed(cfg.skills.seed, "finetune_prompt")
    setup_torch(threads, seed)
    bb = load_backbone(inputs.backbone or {"name": "random"})
    ck = torch.load(inputs.s_onis, map_location=current_device(), weights_only=False)
    enc = SOnIS.from_checkpoint(ck, inputs.s_onis)
    tuned, stats = finetune(cfg, enc, bb, DatasetIndex(inputs.index), seed)
    curves = stats.pop("curves")
    ck = {**ck, "theta_p": {"ctx": tuned.theta_p}, "z_match": torch.as_tensor(tuned.z_match),
          "finetune": {**stats, "seed": seed, "params": cfg.get("domain_shift")}}
    save_checkpoint(out, ck)
    log_curves(rec, "finetune_prompt", curves)
    log.info("prompt fine-tune on %s (%d pairs, domain %s, noise %s): accuracy %.3f -> %.3f -> %s", stats["episodes"],
             stats["pairs"], stats["domain_shift"], stats["video_noise"], stats["accuracy_before"],
             stats["accuracy_after"], out)
    return {k: v for k, v in stats.items() if k != "episodes"} | {"seed": seed, "seconds": time.time() - t0}
