"""Phi_L: instruction embeddings with the pipeline's CLIP backbone, cached."""
from __future__ import annotations

import numpy as np

from onis.utils.errors import ModelNotTrained, need


class TextEmbedder:
    """Phi_L of instructions with the pipeline's CLIP backbone (loaded on first use), cached;
    ``known`` pre-fills the cache (e.g. the embeddings stored in a checkpoint)."""

    def __init__(self, backbone_spec: str | None, known: dict | None = None):
        self.spec = backbone_spec
        self._bb = None
        self._cache = {k: np.asarray(v, np.float32) for k, v in (known or {}).items()}

    @property
    def backbone(self):
        if self._bb is None:
            from onis.clip.backbone import load_backbone

            if not self.spec:
                raise ModelNotTrained("this needs the CLIP backbone (backbone.json): pass it among the inputs")
            self._bb = load_backbone(need(self.spec, "CLIP backbone spec"))
        return self._bb

    def __call__(self, text: str) -> np.ndarray:
        if text not in self._cache:
            import torch

            with torch.no_grad():
                self._cache[text] = np.asarray(self.backbone.encode_text([text]).float()[0], np.float32)
        return self._cache[text]
