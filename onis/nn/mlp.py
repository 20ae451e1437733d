"""Multi-layer perceptron as the paper's tables describe them ("5 FC with 128 units")."""
from __future__ import annotations

import torch
from torch import nn

_ACTS = {"leaky_relu": lambda: nn.LeakyReLU(0.01), "relu": nn.ReLU, "tanh": nn.Tanh, "gelu": nn.GELU}


class MLP(nn.Module):
    """``n_layers`` fully connected layers: in -> hidden x (n_layers - 1) -> out.

    The activation follows every layer but the last; ``out_act`` optionally follows the last.
    """

    def __init__(self, in_dim: int, out_dim: int, hidden: int = 128, n_layers: int = 5,
                 activation: str = "leaky_relu", out_act: str | None = None, dropout: float = 0.0):
        super().__init__()
        if n_layers < 1:
            raise ValueError(f"n_layers = {n_layers} must be >= 1")
        if activation not in _ACTS or (out_act is not None and out_act not in _ACTS):
            raise ValueError(f"activation must be one of {sorted(_ACTS)}")
        dims = [in_dim] + [hidden] * (n_layers - 1) + [out_dim]
        layers: list[nn.Module] = []
        for i in range(n_layers):
            layers.append(nn.Linear(dims[i], dims[i + 1]))
            if i < n_layers - 1:
                layers.append(_ACTS[activation]())
                if dropout > 0:
                    layers.append(nn.Dropout(dropout))
        if out_act is not None:
            layers.append(_ACTS[out_act]())
        self.net = nn.Sequential(*layers)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x)
