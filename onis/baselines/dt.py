"""Decision Transformer (Chen et al. 2021; V-DT / L-DT) and Multi-game DT (Lee et al. 2022;
Multi-DT), the paper's DT baselines (Sec. 4.2, App. B.2 table "Hyperparameters for DT",
App. "Additional Baseline: Multigame-DT").

Shared GPT (3 layers, embedding 128, 4 heads, dropout 0.1 (:class:`onis.nn.FastDropout` outside
the attention weights), causal self-attention over the
interleaved tokens of the last ``context_len`` steps).  The CLIP embedding of the
instruction (L-DT, Multi-DT) or demonstration (V-DT) is concatenated to every state before
the state embedding.  Every token gets the embedding of its absolute timestep.

* **DT**: tokens ``(R_t, s_t, a_t)`` per step with the continuous return-to-go from subtask
  progress (:func:`onis.baselines.common.returns_to_go`); ``a_t`` is predicted from the output
  at ``s_t``'s token (MSE).  Inference: ``R_0 = 1`` (the whole task), then ``R_t = 1 -
  n_completed / K``.
* **Multi-DT**: tokens ``(s_t, R_t, a_t)`` with the return discretised into ``return_bins``
  tokens (bin ``round(R (bins-1))``); the output at ``s_t`` predicts the return bin
  (cross-entropy), the output at ``R_t`` the action (MSE).  Inference with expert-return
  conditioning: the return token is ``argmax_R log P(R | s_t, ...) + kappa R`` (Multi-game
  DT's ``P(R) exp(kappa R)``, kappa = ``expert_kappa``; argmax instead of sampling keeps
  evaluation deterministic).

The causal mask guarantees that nothing at step t sees step t+1 (``tests/test_baselines.py``).
"""
from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from onis.nn import FastDropout

from . import common
from .family import BaselineFamily


class DecisionTransformer(common.StateNorm):
    def __init__(self, state_dim: int, ctx_dim: int, action_dim: int, embed_dim: int = 128, n_layers: int = 3,
                 n_heads: int = 4, dropout: float = 0.1, context_len: int = 20, max_timestep: int = 1024,
                 multigame: bool = False, return_bins: int = 13, expert_kappa: float = 10.0):
        super().__init__()
        self.context_len, self.max_timestep = context_len, max_timestep
        self.multigame, self.return_bins, self.expert_kappa = multigame, return_bins, expert_kappa
        d = embed_dim
        self.embed_s = nn.Linear(state_dim + ctx_dim, d)
        self.embed_a = nn.Linear(action_dim, d)
        self.embed_R = nn.Embedding(return_bins, d) if multigame else nn.Linear(1, d)
        self.embed_t = nn.Embedding(max_timestep, d)
        self.ln = nn.LayerNorm(d)
        self.drop = FastDropout(dropout)
        layer = nn.TransformerEncoderLayer(d, n_heads, 4 * d, dropout=dropout, activation="gelu", batch_first=True,
                                           norm_first=True)
        self.gpt = nn.TransformerEncoder(layer, n_layers, enable_nested_tensor=False)
        for lyr in self.gpt.layers:   # the residual and feed-forward dropouts (attention's stays torch's)
            lyr.dropout, lyr.dropout1, lyr.dropout2 = (FastDropout(dropout) for _ in range(3))
        self.ln_f = nn.LayerNorm(d)
        self.head_a = nn.Sequential(nn.Linear(d, action_dim), nn.Tanh())
        self.head_R = nn.Linear(d, return_bins) if multigame else None
        self._init_norm(state_dim, locals(), ctx_dim)

    def return_bin(self, R: torch.Tensor) -> torch.Tensor:
        return (R.clamp(0, 1) * (self.return_bins - 1)).round().long()

    def forward(self, s, ctx, a, R, t) -> dict:
        """s (B, L, S), ctx (B, C), a (B, L, A), R (B, L) (float; binned here for Multi-DT),
        t (B, L) -> {"action": (B, L, A), "return_logits": (B, L, bins) | None}."""
        B, L, _ = s.shape
        te = self.embed_t(t.clamp(0, self.max_timestep - 1))
        ctx = self.norm_ctx(ctx)
        es = self.embed_s(torch.cat([s, ctx[:, None].expand(B, L, ctx.shape[-1])], -1)) + te
        ea = self.embed_a(a) + te
        eR = (self.embed_R(self.return_bin(R)) if self.multigame else self.embed_R(R[..., None])) + te
        order = (es, eR, ea) if self.multigame else (eR, es, ea)
        x = self.drop(self.ln(torch.stack(order, 2).reshape(B, 3 * L, -1)))
        mask = nn.Transformer.generate_square_subsequent_mask(3 * L)
        h = self.ln_f(self.gpt(x, mask=mask, is_causal=True)).reshape(B, L, 3, -1)
        if self.multigame:
            return {"action": self.head_a(h[:, :, 1]), "return_logits": self.head_R(h[:, :, 0])}
        return {"action": self.head_a(h[:, :, 1]), "return_logits": None}

    def losses(self, w: dict, ctx: torch.Tensor) -> dict:
        out = self(w["s"], ctx, w["x"] if "x" in w else w["a"], w["rtg"], w["t"])   # tokens: executed; labels: a
        m = w["valid"].float()
        n = m.sum().clamp_min(1.0)
        bc = (((out["action"].float() - w["a"]) ** 2).mean(-1) * m).sum() / n   # float32 under a bf16 autocast too
        if self.multigame:
            ce = F.cross_entropy(out["return_logits"].float().flatten(0, 1), self.return_bin(w["rtg"]).flatten(),
                                 reduction="none")
            ret = (ce * m.flatten()).sum() / n
        else:
            ret = bc * 0.0
        return {"total": bc + ret, "bc": bc, "ret": ret}


class DTPolicy(common.BaselinePolicy):
    """The last ``context_len`` steps of each env (all envs of a batch step in lockstep, so
    the windows share one length)."""

    def _act(self, rows, s, rtg):
        m = self.model
        L = m.context_len
        n_hist = int(self.t[rows[0]])
        if (self.t[rows] != n_hist).any():
            raise ValueError("DTPolicy: the envs of a batch must step in lockstep")
        t0 = max(0, n_hist + 1 - L)
        # the window t0 .. now: the current step's state and return written, its action still 0
        S = torch.as_tensor(self.states[rows, t0:n_hist + 1])
        A = torch.as_tensor(self.actions[rows, t0:n_hist + 1])
        R = torch.as_tensor(self.returns[rows, t0:n_hist + 1])
        T = torch.arange(t0, n_hist + 1)[None].expand(len(rows), -1)
        ctx = self.ctx[torch.as_tensor(rows)]
        if m.multigame:  # expert-return conditioning: pick R_t from the model's return distribution
            logits = m(S, ctx, A, R, T)["return_logits"][:, -1]
            values = torch.linspace(0, 1, m.return_bins)
            R[:, -1] = values[(F.log_softmax(logits, -1) + m.expert_kappa * values).argmax(-1)]
            for j, r in enumerate(rows):
                rtg[j] = float(R[j, -1])  # recorded as the step's return token
        return m(S, ctx, A, R, T)["action"][:, -1].cpu().numpy()



class DTFamily(BaselineFamily):
    name, model_cls, policy_cls = "dt", DecisionTransformer, DTPolicy

    def build(self, cfg, ts: common.TrainSet, spec) -> DecisionTransformer:
        """``spec``: the registry entry (its ``train_modality`` conditions the model; ``multigame``: Multi-DT)."""
        modality, multigame = spec.train_modality, spec.multigame
        p = self.params(cfg)
        ctx = ts.context(modality)
        return DecisionTransformer(state_dim=ts.states[0].shape[1], ctx_dim=ctx.shape[1],
                                   action_dim=ts.actions[0].shape[1], embed_dim=int(p.embed_dim),
                                   n_layers=int(p.n_layers), n_heads=int(p.n_heads), dropout=float(p.dropout),
                                   context_len=int(p.context_len),
                                   max_timestep=max(len(x) for x in ts.states) + 4 * int(cfg.env.max_steps_per_subtask),
                                   multigame=multigame, return_bins=int(p.return_bins),
                                   expert_kappa=float(p.expert_kappa))

    def window(self, model: DecisionTransformer) -> int:
        return model.context_len

    def step_fn(self, model: DecisionTransformer, ts: common.TrainSet, spec, data: common.Steps, draw, seed: int):
        """Windows of ``context_len`` steps starting at a uniformly drawn train step (right-padded
        and masked past the episode end; causal attention keeps the pads out of real steps)."""
        ctx = ts.demonstrations(spec.train_modality, seed + 2)
        offsets = torch.arange(model.context_len)

        def step(i):
            idx = draw()
            out = model.losses(data.window(idx, offsets), ctx(data.ep[idx]))
            return out["total"], {"bc": float(out["bc"].detach()), "ret": float(out["ret"].detach())}

        return step
