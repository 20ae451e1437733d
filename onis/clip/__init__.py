"""CLIP backbones, frame / clip / text embeddings, the CoOp prompt learner, and the
in-pipeline ``domain`` backbone (see the modules' docstrings and docs/method.md, section 5).

Heavy imports (torch, open_clip) happen in the submodules, not here.
"""
from __future__ import annotations

__all__ = ["load_backbone", "Backbone", "PromptLearner", "clip_embedding", "clip_embeddings_all",
           "read_embeddings", "WeightsUnavailable", "resolve_backbone"]


def __getattr__(name):  # lazy: `from onis.clip import load_backbone` imports torch only then
    if name in ("load_backbone", "Backbone", "WeightsUnavailable", "resolve_backbone"):
        from onis.clip import backbone

        return getattr(backbone, name)
    if name == "PromptLearner":
        from onis.clip.prompt import PromptLearner

        return PromptLearner
    if name in ("clip_embedding", "clip_embeddings_all", "read_embeddings"):
        from onis.clip import embed

        return getattr(embed, name)
    raise AttributeError(name)
