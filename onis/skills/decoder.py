"""The semantic skill decoder Phi_dec: (s_{t0}, s_t, z_t) -> P(skill done).

Paper Sec. 3.2 (``termination:bce``) and Appendix B: 4 FC layers of 128 units, leaky ReLU
(``onis.nn.MLP``), trained with BCE on the skill-done labels of ``labels_<enc>.h5``
(``t0`` = the first step of the current skill run).  States are standardised with the
train data's mean / std (stored with the model).
"""

from __future__ import annotations

import logging
import time

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from onis.nn import MLP
from onis.stage_io import Inputs
from onis.utils.seeding import setup_torch
from onis.train import fit, log_curves, save_checkpoint
from onis.utils.device import current as current_device, generator as torch_generator

log = logging.getLogger(__name__)


class SkillDecoder(nn.Module):
    def __init__(self, state_dim: int, skill_dim: int, hidden: int = 128, n_layers: int = 4,
                 activation: str = "leaky_relu"):
        super().__init__()
        self.net = MLP(2 * state_dim + skill_dim, 1, hidden=hidden, n_layers=n_layers, activation=activation)
        self.register_buffer("state_mean", torch.zeros(state_dim))
        self.register_buffer("state_std", torch.ones(state_dim))

    def forward(self, s0: torch.Tensor, st: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        """Logits (B,) from raw states and skill embeddings."""
        n = lambda s: (s - self.state_mean) / self.state_std  # noqa: E731
        return self.net(torch.cat([n(s0), n(st), z], 1)).squeeze(1)

    @torch.no_grad()
    def prob(self, s0, st, z) -> torch.Tensor:
        return torch.sigmoid(self(s0, st, z))


def train(dec: SkillDecoder, states: torch.Tensor, t0_rows: torch.Tensor, z: torch.Tensor, y: torch.Tensor,
          batch: int, steps: int, lr: float, seed: int, desc: str = "skill decoder"):
    """states (N, S) of all steps; t0_rows (N,) row of s_{t0}; z (N, D); y (N,) done labels."""
    st = states.double()
    dec.state_mean.copy_(st.mean(0).float())
    std = st.std(0).float()
    dec.state_std.copy_(torch.where(std < 1e-6, torch.ones_like(std), std))
    gen = torch_generator(seed)
    n = states.shape[0]
    yf = y.float()

    def step(i):
        b = torch.randint(0, n, (min(batch, n),), generator=gen)
        logit = dec(states[t0_rows[b]], states[b], z[b])
        loss = F.binary_cross_entropy_with_logits(logit, yf[b])
        acc = ((logit > 0).float() == yf[b]).float().mean()
        return loss, {"acc": float(acc)}

    return fit([(dec.parameters(), lr)], step, steps, desc)


def load(path: str):
    ck = torch.load(path, map_location=current_device(), weights_only=False)
    if ck.get("kind") != "skill_decoder":
        raise ValueError(f"{path}: not a skill decoder checkpoint")
    dec = SkillDecoder(**ck["arch"])
    dec.load_state_dict(ck["state_dict"])
    dec.eval()
    return dec, ck


def run_stage(cfg, encoder: str, inputs: "Inputs", out: str, threads: int, rec) -> dict:
    from onis.data.index import DatasetIndex
    from onis.skills.labels import read_labels
    from onis.utils.seeding import derive_seed

    t_start = time.time()
    p = cfg.skills.decoder
    seed = derive_seed(cfg.skills.seed, "train_skill_decoder", encoder)
    setup_torch(threads, seed)
    labels, skill_set, attrs = read_labels(inputs.labels[encoder])
    idx = DatasetIndex(inputs.index)
    S, T0, Z, Y = [], [], [], []
    off = 0
    for ep in idx:
        lab = labels[(ep.config_id, ep.key)]
        s = ep.load(["states"])["states"].astype(np.float32)
        S.append(s)
        T0.append(off + lab["skill_start"])
        Z.append(lab["skill"])
        Y.append(lab["done"])
        off += len(s)
    states = torch.as_tensor(np.concatenate(S))
    zidx = torch.as_tensor(np.concatenate(Z))
    z = torch.as_tensor(skill_set.astype(np.float32))[zidx]
    y = torch.as_tensor(np.concatenate(Y).astype(np.int64))
    t0 = torch.as_tensor(np.concatenate(T0))
    torch.manual_seed(seed)
    arch = dict(state_dim=int(states.shape[1]), skill_dim=int(skill_set.shape[1]), hidden=int(p.hidden),
                n_layers=int(p.n_layers), activation=str(p.activation))
    dec = SkillDecoder(**arch)
    curves = train(dec, states, t0, z, y, int(p.batch_size), int(p.steps), float(p.lr), seed,
                   desc=f"decoder {encoder}")
    dec.eval()
    with torch.no_grad():
        pr = torch.cat([dec(states[t0[i:i + 8192]], states[i:i + 8192], z[i:i + 8192]) for i in
                        range(0, len(y), 8192)]) > 0
    yb = y.bool()
    tp = int((pr & yb).sum())
    stats = {"steps_data": int(len(y)), "positive_fraction": float(y.float().mean()),
             "train_precision": tp / max(1, int(pr.sum())), "train_recall": tp / max(1, int(yb.sum())),
             "seed": seed, "seconds": time.time() - t_start,
             "loss_first": curves["loss"][0], "loss_last": curves["loss"][-1]}
    ck = {"kind": "skill_decoder", "encoder": encoder, "arch": arch, "state_dict": dec.state_dict(),
          "seed": seed, "params": cfg.get("skills.decoder"), "curves": curves,
          "train": {k: v for k, v in stats.items() if k != "seconds"},   # no wall time: reruns give the same bytes
          "backbone": attrs.get("backbone", "?")}
    save_checkpoint(out, ck)
    log_curves(rec, f"decoder_{encoder}", curves)
    log.info("decoder %s: %s -> %s", encoder, stats, out)
    return stats
