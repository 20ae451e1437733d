"""Vector quantizer with the straight-through estimator (paper `eqn:vector_quantization`,
van den Oord et al. 2017).

``q(z) = argmin_j ||z - c_j||``; the forward pass returns the nearest code, the backward
pass copies the gradient to ``z`` (straight-through).  The loss is the VQ-VAE codebook term
plus ``beta`` times the commitment term.  ``enabled=False`` turns the quantizer into the
identity (the ablations' "wo/ VQ"), with a zero loss.

Codebook initialisation: at the first training batch the codes are set to randomly chosen
input vectors (a common remedy for codebook collapse: a codebook initialised far from the
encoder's outputs leaves most codes unused).  ``data_init=False`` keeps the uniform
initialisation.
"""
from __future__ import annotations

from typing import NamedTuple

import torch
import torch.nn.functional as F
from torch import nn


class VQOutput(NamedTuple):
    z_q: torch.Tensor        # quantized (straight-through) vectors, same shape as the input
    loss: torch.Tensor       # codebook + beta * commitment
    indices: torch.Tensor    # code index per vector (-1 when disabled)


class VectorQuantizer(nn.Module):
    def __init__(self, num_codes: int, dim: int, beta: float = 0.25, enabled: bool = True,
                 data_init: bool = True):
        super().__init__()
        if num_codes < 1 or dim < 1:
            raise ValueError("num_codes and dim must be >= 1")
        self.num_codes, self.dim, self.beta, self.enabled = num_codes, dim, beta, enabled
        self.codebook = nn.Embedding(num_codes, dim)
        nn.init.uniform_(self.codebook.weight, -1.0 / num_codes, 1.0 / num_codes)
        self.register_buffer("initialized", torch.tensor(not data_init))

    @torch.no_grad()
    def _init_from(self, z: torch.Tensor) -> None:
        flat = z.detach().reshape(-1, self.dim)
        idx = torch.randint(len(flat), (self.num_codes,), device=z.device) if len(flat) < self.num_codes \
            else torch.randperm(len(flat), device=z.device)[: self.num_codes]
        self.codebook.weight.copy_(flat[idx] + 1e-3 * torch.randn_like(flat[idx]))
        self.initialized.fill_(True)

    def nearest(self, z: torch.Tensor) -> torch.Tensor:
        flat = z.reshape(-1, self.dim)
        d = (flat.pow(2).sum(1, keepdim=True) - 2 * flat @ self.codebook.weight.t()
             + self.codebook.weight.pow(2).sum(1)[None])
        return d.argmin(1).reshape(z.shape[:-1])

    def forward(self, z: torch.Tensor) -> VQOutput:
        if not self.enabled:
            return VQOutput(z, z.new_zeros(()), torch.full(z.shape[:-1], -1, dtype=torch.long, device=z.device))
        if self.training and not bool(self.initialized):
            self._init_from(z)
        idx = self.nearest(z)
        q = self.codebook(idx)
        loss = F.mse_loss(q, z.detach()) + self.beta * F.mse_loss(z, q.detach())
        z_q = z + (q - z).detach()
        return VQOutput(z_q, loss, idx)

    @torch.no_grad()
    def usage(self, indices: torch.Tensor) -> torch.Tensor:
        """Fraction of vectors assigned to each code."""
        idx = indices[indices >= 0].reshape(-1)
        return torch.bincount(idx, minlength=self.num_codes).float() / max(1, idx.numel())
