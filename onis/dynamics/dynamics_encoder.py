"""Dynamics encoder psi_enc and inverse dynamics decoder psi_dec (paper `eqn:quantization`,
`eqn:vector_quantization`, `equ:L_REC`; Appendix B: "3 FC with LSTM", leaky ReLU, M = 20
codes of dim 10, psi_dec "5 FC with 128 units").

psi^c_enc: each (s_i, a_i) of the sub-trajectory tau_t goes through 2 FC layers, an LSTM
reads the H0 steps, and a third FC maps its last hidden state to the code dimension
(``dynamics_encoder.n_fc_layers``, ``.recurrent``, ``.activation``); the
vector quantizer q (straight-through) gives h^q_t.  ``vq=False`` leaves h_t continuous
(the ablation "wo/ VQ").
"""
from __future__ import annotations

import torch
from torch import nn

from onis.nn import MLP, VectorQuantizer
from onis.nn.vq import VQOutput


_RECURRENT = {"lstm": nn.LSTM, "gru": nn.GRU}


class DynamicsEncoder(nn.Module):
    """``n_fc_layers`` FC layers in all: ``n_fc_layers - 1`` per step before the recurrent
    layer (``lstm`` | ``gru``), one after it (the head to the code dimension)."""

    def __init__(self, state_dim: int, action_dim: int, hidden: int = 128, codebook_dim: int = 10,
                 codebook_size: int = 20, vq: bool = True, vq_beta: float = 0.25, n_fc_layers: int = 3,
                 recurrent: str = "lstm", activation: str = "leaky_relu"):
        super().__init__()
        if n_fc_layers < 2 or recurrent not in _RECURRENT:
            raise ValueError(f"n_fc_layers must be >= 2 and recurrent one of {sorted(_RECURRENT)}")
        self.step_fc = MLP(state_dim + action_dim, hidden, hidden=hidden, n_layers=n_fc_layers - 1,
                           activation=activation, out_act=activation)
        self.rnn = _RECURRENT[recurrent](hidden, hidden, batch_first=True)
        self.head = nn.Linear(hidden, codebook_dim)
        self.vq = VectorQuantizer(codebook_size, codebook_dim, beta=vq_beta, vq=vq)
        self.codebook_dim = codebook_dim

    def continuous(self, tau: torch.Tensor) -> torch.Tensor:
        """psi^c_enc: (B, H0, s+a) -> (B, codebook_dim)."""
        _, h = self.rnn(self.step_fc(tau))
        h = h[0] if isinstance(h, tuple) else h        # LSTM: (h, c)
        return self.head(h[-1])

    def forward(self, tau: torch.Tensor) -> VQOutput:
        return self.vq(self.continuous(tau))


class InverseDynamicsDecoder(nn.Module):
    """psi_dec: (s_i, s_{i+1}, h) -> a_i."""

    def __init__(self, state_dim: int, action_dim: int, codebook_dim: int = 10, hidden: int = 128,
                 n_layers: int = 5, activation: str = "leaky_relu"):
        super().__init__()
        self.net = MLP(2 * state_dim + codebook_dim, action_dim, hidden=hidden, n_layers=n_layers, activation=activation)

    def forward(self, s: torch.Tensor, s_next: torch.Tensor, h: torch.Tensor) -> torch.Tensor:
        return self.net(torch.cat([s, s_next, h], dim=-1))
