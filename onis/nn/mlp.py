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


class FiLMMLP(MLP):
    """An :class:`MLP` whose hidden layers are modulated by a conditioning vector ``c``
    (FiLM, Perez et al. 2018; BC-Z conditions its policy on the task embedding this way):
    after each hidden layer's activation, ``h <- (1 + gamma_i(c)) * h + beta_i(c)`` with
    ``gamma_i, beta_i`` linear in ``c``, initialised to zero (the unconditioned MLP at the start)."""

    def __init__(self, in_dim: int, out_dim: int, cond_dim: int, hidden: int = 128, n_layers: int = 5,
                 activation: str = "leaky_relu", out_act: str | None = None, dropout: float = 0.0):
        super().__init__(in_dim, out_dim, hidden=hidden, n_layers=n_layers, activation=activation,
                         out_act=out_act, dropout=dropout)
        if n_layers < 2:
            raise ValueError(f"FiLM needs a hidden layer (n_layers = {n_layers} < 2)")
        self.film = nn.Linear(cond_dim, 2 * hidden * (n_layers - 1))
        nn.init.zeros_(self.film.weight)
        nn.init.zeros_(self.film.bias)
        # the index in self.net after which each hidden layer's output is modulated
        acts = [i for i, m in enumerate(self.net) if isinstance(m, (nn.LeakyReLU, nn.ReLU, nn.Tanh, nn.GELU))]
        self._after = set(acts[: n_layers - 1])

    def forward(self, x: torch.Tensor, c: torch.Tensor) -> torch.Tensor:  # type: ignore[override]
        gb = self.film(c).chunk(2 * len(self._after), -1)
        j = 0
        for i, layer in enumerate(self.net):
            x = layer(x)
            if i in self._after:
                x = (1.0 + gb[2 * j]) * x + gb[2 * j + 1]
                j += 1
        return x
