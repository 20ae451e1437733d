"""BC-Z (Jang et al. 2022) as the paper's baseline (Sec. 4.2, App. B.2, table "Hyperparameters
for BC-Z").

* Language regression network ``g`` (5 FC x 512, ``onis.nn.MLP``): the CLIP video embedding
  ``Phi_V(v)`` of an episode -> the language embedding of its instruction ``Phi_L(l)``,
  trained with BC-Z's cosine loss ``1 - cos(g(Phi_V(v)), Phi_L(l))``.
* Policy ``pi(s_t, (s, a)_{t-10:t}, e)``: an MLP on the current state, the history of the
  last 10 state-action pairs (padded with the first state and zero actions) and the task
  embedding ``e``; behaviour cloning (MSE).  As in BC-Z the policy is trained conditioned
  on *either* embedding: ``e = Phi_L(l)`` for half of each batch and ``e = g(Phi_V(v))`` for
  the other half (normalised), so one model serves both modalities.
* ``conditioning`` (``baselines.bcz.conditioning``; the paper is silent): ``film``, BC-Z's own
  design, modulates every hidden layer of the policy by the task embedding
  (:class:`onis.nn.FiLMMLP`); ``concat`` appends it to the policy's input, where the ~1,700-d
  state-action history dominates it.
* ``action_history_dropout`` (ours, default 0 = the paper's full history): zero the past
  actions of a training sample with this probability.  With the last actions in its input a
  BC policy learns to copy the previous action (the copycat problem: on the quick data,
  copying a_{t-1} has about the BC loss the trained policy reaches, and zeroing the action
  history multiplies its error by 10-30), which hurts it in closed loop.
* Inference: language ``e = Phi_L(instruction)``; video ``e = g(Phi_V(demo))``.
"""
from __future__ import annotations

import torch
import torch.nn.functional as F

from onis.nn import MLP, FiLMMLP
from onis.params import CONDITIONINGS
from onis.utils.device import generator as torch_generator

from . import common
from .family import BaselineFamily


class BCZ(common.StateNorm):
    def __init__(self, state_dim: int, action_dim: int, video_dim: int, text_dim: int, history: int = 10,
                 reg_layers: int = 5, reg_hidden: int = 512, policy_layers: int = 5, policy_hidden: int = 256,
                 action_history_dropout: float = 0.0, conditioning: str = "concat"):
        super().__init__()
        if conditioning not in CONDITIONINGS:
            raise ValueError(f"conditioning {conditioning!r} not one of {list(CONDITIONINGS)}")
        self.history, self.action_history_dropout, self.conditioning = history, action_history_dropout, conditioning
        self.regress = MLP(video_dim, text_dim, hidden=reg_hidden, n_layers=reg_layers, activation="relu")
        obs_dim = state_dim + history * (state_dim + action_dim)
        if conditioning == "film":
            self.policy = FiLMMLP(obs_dim, action_dim, text_dim, hidden=policy_hidden, n_layers=policy_layers,
                                  activation="relu")
        else:
            self.policy = MLP(obs_dim + text_dim, action_dim, hidden=policy_hidden, n_layers=policy_layers,
                              activation="relu")
        self._init_norm(state_dim, locals())

    def embed_video(self, video: torch.Tensor) -> torch.Tensor:
        return F.normalize(self.regress(video), dim=-1)

    def forward(self, s: torch.Tensor, hs: torch.Tensor, ha: torch.Tensor, e: torch.Tensor) -> torch.Tensor:
        """s (B, S), history states (B, L, S), actions (B, L, A), embedding (B, D) -> actions."""
        obs = torch.cat([s, hs.flatten(1), ha.flatten(1)], 1)
        if self.conditioning == "film":
            return self.policy(obs, e)
        return self.policy(torch.cat([obs, e], 1))

    def losses(self, s, hs, ha, a, video, text, gen=None) -> dict:
        ev = self.embed_video(video)
        reg = (1.0 - (ev * F.normalize(text, dim=-1)).sum(-1)).mean()
        use_video = torch.rand(len(s), generator=gen) < 0.5
        e = torch.where(use_video[:, None], ev, F.normalize(text, dim=-1))
        if self.action_history_dropout > 0:
            ha = ha * (torch.rand(len(s), 1, 1, generator=gen) >= self.action_history_dropout)
        bc = F.mse_loss(self(s, hs, ha, e), a)
        return {"total": reg + bc, "reg": reg, "bc": bc}


class BCZPolicy(common.BaselinePolicy):
    def _reset(self, n):
        with torch.no_grad():
            self.e = self.model.embed_video(self.ctx) if self.modality == "video" else F.normalize(self.ctx, dim=-1)

    def _act(self, rows, s, rtg):
        S, A = self.history(rows, self.model.history)
        hs, ha = torch.as_tensor(S), torch.as_tensor(A)
        return self.model(torch.as_tensor(s[rows]), hs, ha, self.e[torch.as_tensor(rows)]).cpu().numpy()



class BCZFamily(BaselineFamily):
    name, model_cls, policy_cls = "bcz", BCZ, BCZPolicy

    def build(self, cfg, ts: common.TrainSet, spec=None) -> BCZ:
        """``spec``: the registry entry (BC-Z is trained with both conditionings: unused)."""
        p = self.params(cfg)
        return BCZ(state_dim=ts.states[0].shape[1], action_dim=ts.actions[0].shape[1], video_dim=ts.video.shape[1],
                   text_dim=ts.texts.shape[1], history=int(p.subtraj_len), reg_layers=int(p.n_layers),
                   reg_hidden=int(p.hidden), policy_layers=int(p.policy_layers), policy_hidden=int(p.policy_hidden),
                   action_history_dropout=float(p.action_history_dropout), conditioning=str(p.conditioning))

    def window(self, model: BCZ) -> int:
        return model.history

    def step_fn(self, model: BCZ, ts: common.TrainSet, spec, data: common.Steps, draw, seed: int):
        """Each row: its last ``history`` steps (padded at the episode start) and the episode's
        video (or, with ``baselines.video_pairing: task``, another episode's of its task) and
        instruction embeddings."""
        gen = torch_generator(seed + 1)
        video, text = ts.demonstrations("video", seed + 2), ts.demonstrations("language", seed + 2)
        offsets = torch.arange(-model.history, 1)

        def step(i):
            idx = draw()
            w = data.window(idx, offsets)
            e = data.ep[idx]
            out = model.losses(w["s"][:, -1], w["s"][:, :-1], w["x"][:, :-1], w["a"][:, -1], video(e), text(e), gen)
            return out["total"], {"reg": float(out["reg"].detach()), "bc": float(out["bc"].detach())}

        return step
