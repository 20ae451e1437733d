"""Shared neural-network blocks: MLP (plain and FiLM-conditioned), vector quantizer, contrastive losses (written once)."""
from .contrastive import cosine_logits, info_nce, paired_info_nce
from .mlp import MLP, FiLMMLP
from .vq import VectorQuantizer

__all__ = ["MLP", "FiLMMLP", "VectorQuantizer", "cosine_logits", "info_nce", "paired_info_nce"]
