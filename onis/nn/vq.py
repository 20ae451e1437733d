"""Vector quantizer with the straight-through estimator (paper `eqn:vector_quantization`,
van den Oord et al. 2017).

``q(z) = argmin_j ||z - c_j||``; the forward pass returns the nearest code, the backward
pass copies the gradient to ``z`` (straight-through).  The loss is the VQ-VAE codebook term
plus ``beta`` times the commitment term.  ``vq=False`` turns the quantizer into the
identity (the ablations' "wo/ VQ"), with a zero loss and index -1 for every vector.
The argument names are the params keys (``dynamics_encoder.codebook_size``, ``.codebook_dim``, ``.vq``).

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
    indices: torch.Tensor    # code index per vector (-1 without quantization, vq=False)


class VectorQuantizer(nn.Module):
    def __init__(self, codebook_size: int, codebook_dim: int, beta: float = 0.25, vq: bool = True,
                 data_init: bool = True):
        super().__init__()
        if codebook_size < 1 or codebook_dim < 1:
            raise ValueError("codebook_size and codebook_dim must be >= 1")
        self.codebook_size, self.codebook_dim, self.beta, self.vq = codebook_size, codebook_dim, beta, vq
        self.codebook = nn.Embedding(codebook_size, codebook_dim)
        nn.init.uniform_(self.codebook.weight, -1.0 / codebook_size, 1.0 / codebook_size)
        self.register_buffer("initialized", torch.tensor(not data_init))

    @torch.no_grad()
    def _init_from(self, z: torch.Tensor) -> None:
        flat = z.detach().reshape(-1, self.codebook_dim)
        idx = torch.randint(len(flat), (self.codebook_size,), device=z.device) if len(flat) < self.codebook_size \
            else torch.randperm(len(flat), device=z.device)[: self.codebook_size]
        self.codebook.weight.copy_(flat[idx] + 1e-3 * torch.randn_like(flat[idx]))
        self.initialized.fill_(True)

    def nearest(self, z: torch.Tensor) -> torch.Tensor:
        flat = z.reshape(-1, self.codebook_dim)
        d = (flat.pow(2).sum(1, keepdim=True) - 2 * flat @ self.codebook.weight.t()
             + self.codebook.weight.pow(2).sum(1)[None])
        return d.argmin(1).reshape(z.shape[:-1])

    def forward(self, z: torch.Tensor) -> VQOutput:
        if not self.vq:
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
        return torch.bincount(idx, minlength=self.codebook_size).float() / max(1, idx.numel())
