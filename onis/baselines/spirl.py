"""SPiRL (Pertsch et al. 2020; V-SPiRL / L-SPiRL), the paper's skill-based baseline
(Sec. 4.2, App. B.2 table "Hyperparameters for SPiRL").

* Skill encoder ``q(z | a_{t:t+H})``: 1 FC layer then an LSTM over the H = 10 actions of a
  chunk; its last output gives the Gaussian posterior (mean, log-variance) of a skill z of
  dimension 20.
* Primitive policy (skill decoder) ``pi(a_k | s_k, z)``: 7 FC x 128 (closed-loop SPiRL),
  reconstructing every action of the chunk (MSE), with SPiRL's ``beta KL(q || N(0, I))``.
* Learned skill prior ``p(z | s_t, c)``: an MLP on the chunk's first state and the CLIP
  conditioning ``c`` (video embedding: V-SPiRL; instruction embedding: L-SPiRL), trained
  with ``KL(sg(q) || p)`` (no gradient into the encoder, as in SPiRL; optimised as the
  cross-entropy ``-E_q[log p]``, which has the same gradients).
* Inference: every H steps the skill is the prior's mean ``z = mu_p(s_t, c)``; the next H
  actions are decoded by the primitive policy from the current state.
"""
from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from onis.nn import MLP
from onis.utils.device import generator as torch_generator

from . import common
from .family import BaselineFamily


def _kl(mu_q, lv_q, mu_p, lv_p) -> torch.Tensor:
    """KL(N(mu_q, e^lv_q) || N(mu_p, e^lv_p)), summed over the last dim."""
    return 0.5 * (lv_p - lv_q + (lv_q.exp() + (mu_q - mu_p) ** 2) / lv_p.exp() - 1.0).sum(-1)


class SPiRL(common.StateNorm):
    def __init__(self, state_dim: int, action_dim: int, ctx_dim: int, H: int = 10, skill_dim: int = 20,
                 enc_fc_layers: int = 1, enc_hidden: int = 128, dec_layers: int = 7, dec_hidden: int = 128,
                 prior_layers: int = 5, prior_hidden: int = 128, beta: float = 5e-4, recurrent: str = "lstm"):
        super().__init__()
        self.H, self.skill_dim, self.beta = H, skill_dim, beta
        self.enc_fc = MLP(action_dim, enc_hidden, hidden=enc_hidden, n_layers=enc_fc_layers, out_act="leaky_relu")
        self.enc_rnn = (nn.LSTM if recurrent == "lstm" else nn.GRU)(enc_hidden, enc_hidden, batch_first=True)
        self.enc_out = nn.Linear(enc_hidden, 2 * skill_dim)
        self.decoder = MLP(state_dim + skill_dim, action_dim, hidden=dec_hidden, n_layers=dec_layers)
        self.prior = MLP(state_dim + ctx_dim, 2 * skill_dim, hidden=prior_hidden, n_layers=prior_layers)
        self._init_norm(state_dim, locals(), ctx_dim)

    def posterior(self, a: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        h, _ = self.enc_rnn(self.enc_fc(a))
        mu, lv = self.enc_out(h[:, -1]).chunk(2, -1)
        return mu, lv.clamp(-10, 4)

    def skill_prior(self, s: torch.Tensor, ctx: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        mu, lv = self.prior(torch.cat([s, self.norm_ctx(ctx)], -1)).chunk(2, -1)
        return mu, lv.clamp(-10, 4)

    def decode(self, s: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        return self.decoder(torch.cat([s, z], -1))

    def losses(self, s: torch.Tensor, a: torch.Tensor, ctx: torch.Tensor, gen=None) -> dict:
        """s (B, H, S), a (B, H, A) of a chunk, ctx (B, C)."""
        mu, lv = self.posterior(a)
        z = mu + (0.5 * lv).exp() * torch.randn(mu.shape, generator=gen)
        B, H, _ = s.shape
        rec = F.mse_loss(self.decode(s, z[:, None].expand(B, H, -1)), a)
        kl = _kl(mu, lv, torch.zeros_like(mu), torch.zeros_like(lv)).mean()
        mu_p, lv_p = self.skill_prior(s[:, 0], ctx)
        mu_q, lv_q = mu.detach(), lv.detach()
        prior_kl = _kl(mu_q, lv_q, mu_p, lv_p).mean()
        # optimised: the cross-entropy -E_q[log p] (+ const) = KL(sg(q) || p) + H(q): the same
        # gradients for the prior, without the entropy of q, which falls as q sharpens and
        # would make the objective rise while every part of the model improves
        prior = 0.5 * (lv_p + (lv_q.exp() + (mu_q - mu_p) ** 2) / lv_p.exp()).sum(-1).mean()
        return {"total": rec + self.beta * kl + prior, "rec": rec, "kl": kl, "prior": prior, "prior_kl": prior_kl}


class SPiRLPolicy(common.BaselinePolicy):
    def _reset(self, n):
        self.z = torch.zeros(n, self.model.skill_dim)
        self.age = np.zeros(n, np.int64)   # steps since the current skill was drawn

    def _act(self, rows, s, rtg):
        m = self.model
        new = [r for r in rows if self.age[r] % m.H == 0]
        if new:
            ri = torch.as_tensor(new)
            self.z[ri] = m.skill_prior(torch.as_tensor(s[new]), self.ctx[ri])[0]
        self.age[rows] += 1
        return m.decode(torch.as_tensor(s[rows]), self.z[torch.as_tensor(rows)]).cpu().numpy()



class SPiRLFamily(BaselineFamily):
    name, model_cls, policy_cls = "spirl", SPiRL, SPiRLPolicy

    def build(self, cfg, ts: common.TrainSet, spec) -> SPiRL:
        """``spec``: the registry entry (its ``train_modality`` conditions the skill prior)."""
        p = self.params(cfg)
        return SPiRL(state_dim=ts.states[0].shape[1], action_dim=ts.actions[0].shape[1],
                     ctx_dim=ts.context(spec.train_modality).shape[1], H=int(p.subtraj_len), skill_dim=int(p.skill_dim),
                     enc_fc_layers=int(p.encoder_fc_layers), enc_hidden=int(p.hidden), dec_layers=int(p.n_layers),
                     dec_hidden=int(p.hidden), prior_layers=int(p.prior_layers), prior_hidden=int(p.prior_hidden),
                     beta=float(p.beta), recurrent=str(p.encoder))

    def window(self, model: SPiRL) -> int:
        return model.H

    def step_fn(self, model: SPiRL, ts: common.TrainSet, spec, data: common.Steps, draw, seed: int):
        """Chunks of H steps starting at a uniformly drawn train step (past the episode end: the
        last state, zero actions, i.e. the expert at rest)."""
        gen = torch_generator(seed + 1)
        ctx = ts.demonstrations(spec.train_modality, seed + 2)
        offsets = torch.arange(model.H)

        def step(i):
            idx = draw()
            w = data.window(idx, offsets)
            out = model.losses(w["s"], w["a"], ctx(data.ep[idx]), gen)
            return out["total"], {k: float(out[k].detach()) for k in ("rec", "kl", "prior", "prior_kl")}

        return step
