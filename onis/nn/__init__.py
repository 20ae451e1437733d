"""Shared neural-network blocks: MLP, vector quantizer, contrastive losses (written once)."""
from .contrastive import cosine_logits, info_nce, paired_info_nce
from .mlp import MLP
from .vq import VectorQuantizer

__all__ = ["MLP", "VectorQuantizer", "cosine_logits", "info_nce", "paired_info_nce"]
