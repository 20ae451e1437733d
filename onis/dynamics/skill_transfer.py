"""Skill transfer module pi_tr (paper `eqn:skill_transfer`; Appendix B: 5 FC with 128 units,
leaky ReLU): (s_t, z_t, h^q_t) -> a_t, trained by behaviour cloning (`equ:L_BC`).

``use_h=False`` (``skill_transfer.dynamics_embedding: false``) is the paper's "OnIS wo/h"
(`fig:tsne-feat-appendix`): pi_tr reads (s_t, z_t) only; h is accepted and ignored."""
from __future__ import annotations

import torch
from torch import nn

from onis.nn import MLP


class SkillTransfer(nn.Module):
    def __init__(self, state_dim: int, skill_dim: int, codebook_dim: int, action_dim: int,
                 hidden: int = 128, n_layers: int = 5, activation: str = "leaky_relu", use_h: bool = True):
        super().__init__()
        self.use_h = bool(use_h)
        self.net = MLP(state_dim + skill_dim + (codebook_dim if self.use_h else 0), action_dim, hidden=hidden,
                       n_layers=n_layers, activation=activation)

    def forward(self, s: torch.Tensor, z: torch.Tensor, h: torch.Tensor) -> torch.Tensor:
        return self.net(torch.cat([s, z, h] if self.use_h else [s, z], dim=-1))
