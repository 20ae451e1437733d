"""Dropout whose mask costs a sixth of torch's on a CPU.

``torch.nn.Dropout`` draws one Bernoulli variate per element (``bernoulli_``), which on a CPU
took 22% of a Decision Transformer training step at the quick sizes (``benchmarks``: the DT
step's profile).  :class:`FastDropout` draws 16 random bits per element instead (random int32s
viewed as int16 pairs, ~6x cheaper to generate) and keeps an element when its bits are at or
above ``round(p * 2^16)``: the drop rate is p to within 2^-17.  Same generator (the global torch
RNG, seeded by ``onis.utils.seeding.setup_torch``), same scaling by ``1 / (1 - p)``, identity in
eval mode.
"""
from __future__ import annotations

import torch
from torch import nn

_LEVELS = 1 << 16


class FastDropout(nn.Module):
    def __init__(self, p: float = 0.5):
        super().__init__()
        if not 0.0 <= p < 1.0:
            raise ValueError(f"dropout probability {p} not in [0, 1)")
        self.p = float(p)
        self._cut = round(self.p * _LEVELS) - _LEVELS // 2   # the threshold on int16 values

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if not self.training or self.p == 0.0:
            return x
        n = x.numel()
        bits = torch.randint(-(1 << 31), (1 << 31) - 1, ((n + 1) // 2,), dtype=torch.int32, device=x.device)
        keep = bits.view(torch.int16)[:n].view(x.shape) >= self._cut
        return x * keep * (1.0 / (1.0 - self.p))

    def extra_repr(self) -> str:
        return f"p={self.p}"
