"""The ``train_transfer_<enc>`` stages: Algorithm 1 on the train data labelled by one skill
encoder (``results/skills/labels_<enc>.h5``) -> ``results/dynamics/transfer_<enc>.pt``.

Hyperparameters: ``dynamics_encoder`` (psi_enc, q, psi_dec, the contrast and its
positive-pair strategy, the ablation switches) and ``skill_transfer`` (pi_tr, steps).
The checkpoint holds the three modules, the state normalisation, the config and the loss
history; MLflow gets the loss curves and the code statistics.
"""
from __future__ import annotations

import logging
import time

import torch

log = logging.getLogger(__name__)


def run_stage(cfg, encoder: str, index: str, labels: str, out: str, threads: int, rec, validate=None) -> dict:
    """``validate(model) -> score``: rollouts on the validation split for model selection
    (``skill_transfer.selection``; built by the caller, onis.evaluate.selection)."""
    from onis.train import save_checkpoint
    from onis.utils.seeding import setup_torch
    from onis.utils.seeding import derive_seed

    from .data import code_purity, load_episodes
    from .train import TransferConfig, dynamics_codes, train_transfer

    t0 = time.time()
    seed = derive_seed(cfg.skill_transfer.seed, "train_transfer", encoder)
    setup_torch(threads, seed)
    tcfg = TransferConfig.from_config(cfg, seed)
    de, st = cfg.dynamics_encoder, cfg.skill_transfer
    if de.batch_size != st.batch_size:
        log.info("train_transfer: batch size %d (skill_transfer.batch_size; dynamics_encoder.batch_size %d)",
                 st.batch_size, de.batch_size)
    episodes, meta = load_episodes(index, labels)
    log.info("train_transfer %s: %d episodes, %d steps, skill dim %d, %s", encoder, len(episodes),
             sum(len(e.states) for e in episodes), episodes[0].skills.shape[1], tcfg)
    model = train_transfer(episodes, tcfg, validate=validate)
    for k in ("bc", "con", "rec", "vq", "codes_used"):
        rec.log_curve(f"transfer_{k}", model.history["step"], model.history[k])
    if model.history["val_step"]:
        rec.log_curve("transfer_val_score", model.history["val_step"], model.history["val_score"])
    for m in (model.encoder, model.decoder, model.policy):
        m.eval()
    with torch.no_grad():
        purity = code_purity(dynamics_codes(model, episodes, seed=seed), meta)
    blob = model.state_dict()
    blob.update({"kind": "transfer", "skill_encoder": encoder, "labels": labels, "code_purity": purity})
    save_checkpoint(out, blob)
    h = model.history
    stats = {"episodes": len(episodes), "steps": st.steps, "seed": seed,
             "bc_first": h["bc"][0], "bc_last": h["bc"][-1], "con_first": h["con"][0], "con_last": h["con"][-1],
             "rec_first": h["rec"][0], "rec_last": h["rec"][-1], "codes_used": h["codes_used"][-1],
             **{f"purity_{k}": v for k, v in purity.items()}, "seconds": time.time() - t0}
    if h["val_step"]:
        stats.update(selected_step=h["selected_step"], val_score_best=max(h["val_score"]),
                     val_score_last=h["val_score"][-1])
    log.info("train_transfer %s: %s -> %s", encoder, {k: round(v, 4) if isinstance(v, float) else v
                                                       for k, v in stats.items()}, out)
    return stats
