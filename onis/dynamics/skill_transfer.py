"""Skill transfer module pi_tr (paper `eqn:skill_transfer`; Appendix B: 5 FC with 128 units,
leaky ReLU): (s_t, z_t, h^q_t) -> a_t, trained by behaviour cloning (`equ:L_BC`)."""
from __future__ import annotations

import torch
from torch import nn

from onis.nn import MLP


class SkillTransfer(nn.Module):
    def __init__(self, state_dim: int, skill_dim: int, code_dim: int, action_dim: int,
                 hidden: int = 128, n_layers: int = 5, activation: str = "leaky_relu"):
        super().__init__()
        self.net = MLP(state_dim + skill_dim + code_dim, action_dim, hidden=hidden, n_layers=n_layers,
                       activation=activation)

    def forward(self, s: torch.Tensor, z: torch.Tensor, h: torch.Tensor) -> torch.Tensor:
        return self.net(torch.cat([s, z, h], dim=-1))
