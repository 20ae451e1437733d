"""Training data of Algorithm 1: every train episode with the skill z_t of each step.

The skills come from the skill-labelling stage (``results/skills/labels_<enc>.h5``, written
by :mod:`onis.skills.labels`): ``skill_emb`` is the embedding of the inferred skill
(S-OnIS: its prompted instruction embedding z in z_L; U-OnIS: its code vector), which is
what pi_tr is conditioned on (paper `eqn:skill_transfer`).
"""
from __future__ import annotations

import h5py
import numpy as np

from onis.data.index import DatasetIndex

from .train import Episode


def load_episodes(index_path: str, labels_path: str, config_ids=None, max_episodes: int | None = None
                  ) -> tuple[list[Episode], list[dict]]:
    """Train episodes (states, actions, skill embeddings) and their metadata (config, m, task)."""
    idx = DatasetIndex(index_path)
    episodes, meta = [], []
    with h5py.File(labels_path, "r") as lab:
        for ref in idx:
            if config_ids is not None and ref.config_id not in config_ids:
                continue
            g = lab[f"data/cfg{ref.config_id}/{ref.key}"]
            d = ref.load(["states", "actions", "executed_actions"])
            z = g["skill_emb"][()].astype(np.float32)
            if len(z) != len(d["states"]):
                raise ValueError(f"{labels_path}: cfg{ref.config_id}/{ref.key}: {len(z)} skill labels "
                                 f"for {len(d['states'])} steps")
            executed = d["executed_actions"].astype(np.float32)
            episodes.append(Episode(d["states"].astype(np.float32), d["actions"].astype(np.float32), z,
                                    None if np.array_equal(executed, d["actions"]) else executed))
            meta.append({"config_id": ref.config_id, "m": ref.m, "task_id": ref.task_id, "key": ref.key})
            if max_episodes and len(episodes) >= max_episodes:
                break
    if not episodes:
        raise ValueError(f"no train episodes in {index_path} (config_ids={config_ids})")
    return episodes, meta


def code_purity(codes: list[np.ndarray], meta: list[dict]) -> dict:
    """How well the dynamics codes separate the training dynamics configs.

    Returns the accuracy of predicting each step's config m from its code by the majority
    m of that code (codes -> m), and the number of codes used.
    """
    c = np.concatenate(codes)
    m = np.concatenate([[x["m"]] * len(k) for k, x in zip(codes, meta)])
    if c.ndim > 1:          # continuous (no VQ): report nothing code-based
        return {"codes_used": 0, "m_from_code_mae": float("nan")}
    pred = np.zeros_like(m)
    for code in np.unique(c):
        sel = c == code
        pred[sel] = np.median(m[sel])
    return {"codes_used": int(len(np.unique(c))), "m_from_code_mae": float(np.abs(pred - m).mean())}
