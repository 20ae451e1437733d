"""Contrastive losses of the paper (`loss:prompt`, `loss:sup`, `loss:unsup`, `equ:L_CON`).

The paper's similarity is ``sim(z, z') = (1/alpha) exp(<z, z'> / (|z| |z'|))`` and its
losses are ``-log(sim(pos) / sum_{neg} sim(neg))``, with the positive *left out* of the
denominator (a decoupled InfoNCE).  Written with the temperature inside the exponent,
``exp(cos / alpha)``, which is the paper's expression at its alpha = 1 (as written, a
factor 1/alpha outside the exponent would cancel between numerator and denominator).
``exclude_positive=False`` gives the usual InfoNCE (positive in the denominator).
"""
from __future__ import annotations

import torch
import torch.nn.functional as F


def cosine_logits(a: torch.Tensor, b: torch.Tensor, alpha: float = 1.0) -> torch.Tensor:
    """cos(a_i, b_j) / alpha for all pairs: (N, D) x (M, D) -> (N, M)."""
    return F.normalize(a, dim=-1) @ F.normalize(b, dim=-1).t() / alpha


def info_nce(logits: torch.Tensor, positive: torch.Tensor, exclude_positive: bool = True,
             valid: torch.Tensor | None = None) -> torch.Tensor:
    """Mean of -log(exp(l_pos) / sum_neg exp(l_neg)) over rows.

    logits: (N, M); positive: (N,) index of each row's positive column; valid: optional
    (N, M) bool mask of columns that may serve as negatives (default: all).
    """
    n = logits.shape[0]
    rows = torch.arange(n, device=logits.device)
    pos = logits[rows, positive]
    mask = torch.ones_like(logits, dtype=torch.bool) if valid is None else valid.clone()
    if exclude_positive:
        mask[rows, positive] = False
    else:
        mask[rows, positive] = True
    neg = logits.masked_fill(~mask, float("-inf"))
    return (torch.logsumexp(neg, dim=1) - pos).mean()


def paired_info_nce(a: torch.Tensor, b: torch.Tensor, alpha: float = 1.0,
                    exclude_positive: bool = True) -> torch.Tensor:
    """Batch contrastive loss where (a_i, b_i) are positive pairs and every other b_j is a
    negative of a_i (and vice versa; the two directions are averaged)."""
    logits = cosine_logits(a, b, alpha)
    target = torch.arange(a.shape[0], device=a.device)
    return 0.5 * (info_nce(logits, target, exclude_positive) + info_nce(logits.t(), target, exclude_positive))
