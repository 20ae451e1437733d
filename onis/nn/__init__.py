"""Shared neural-network blocks: MLP (plain and FiLM-conditioned), vector quantizer, contrastive losses,
a CPU-cheap dropout (written once)."""
from .contrastive import cosine_logits, info_nce, paired_info_nce
from .dropout import FastDropout
from .mlp import MLP, FiLMMLP
from .vq import VectorQuantizer

__all__ = ["MLP", "FiLMMLP", "FastDropout", "VectorQuantizer", "cosine_logits", "info_nce", "paired_info_nce"]
