"""CoOp prompt learner on open_clip's text tower (S-OnIS's ``Phi_L(l; theta_p)``, Sec. 3.2).

A learnable context ``theta_p`` (``n_ctx`` x text width; the paper: 16 x 512 for ViT-B-32)
is placed between the start token and the tokens of each text:
``[SOT] theta_p[0..n_ctx) w_1 .. w_k [EOT]``.  The sequence goes through the frozen text
tower exactly as in ``model.encode_text`` (positional embedding, causal transformer with
its attention mask, ln_final, EOT pooling, projection); the sequence is truncated to the
longest prompt (exact under the causal mask, ~3x faster than the full 77 tokens).
Only ``theta_p`` has gradients: the backbone is frozen (``requires_grad_(False)``) and
is not a sub-module (``state_dict()`` holds ``ctx`` only).

    pl = PromptLearner(backbone, ["slide puck", "close drawer", "push button", "open door"])
    z_L = pl()                                  # (4, D) normalised, differentiable in pl.ctx
    z = pl.encode_with_prompt(["open door"])    # any texts, e.g. instructions at deployment

``init``: None (CoOp's N(0, 0.02) init), a string (its token embeddings, e.g.
"a robot arm will"; ``n_ctx`` = its token count), or a tensor (n_ctx, width).
"""
from __future__ import annotations

from typing import Sequence

import torch
import torch.nn.functional as F
from torch import nn

from onis.clip.backbone import Backbone, run_text_tower


class PromptLearner(nn.Module):
    def __init__(self, backbone: Backbone, class_texts: Sequence[str], n_ctx: int = 16,
                 init: str | torch.Tensor | None = None, ctx_std: float = 0.02):
        super().__init__()
        model = backbone.model
        for p in model.parameters():
            p.requires_grad_(False)
        object.__setattr__(self, "backbone", backbone)  # not a sub-module: not trained, not saved
        width = backbone.text_width
        if isinstance(init, str):
            tok = backbone.tokenize([init])[0]
            n = int(tok.argmax()) - 1  # tokens between SOT and EOT
            with torch.no_grad():
                ctx = model.token_embedding(tok[1:1 + n]).float().clone()
            n_ctx = n
        elif isinstance(init, torch.Tensor):
            ctx = init.detach().float().clone()
            if ctx.ndim != 2 or ctx.shape[1] != width:
                raise ValueError(f"PromptLearner: init tensor must be (n_ctx, {width}), got {tuple(ctx.shape)}")
            n_ctx = ctx.shape[0]
        else:
            ctx = torch.randn(n_ctx, width) * ctx_std
        if n_ctx < 0:
            raise ValueError("PromptLearner: n_ctx must be >= 0")
        self.n_ctx = int(n_ctx)
        self.ctx = nn.Parameter(ctx.to(backbone.device))
        self.class_texts = list(class_texts)
        tokens, eot = self._tokens(self.class_texts)
        self.register_buffer("class_tokens", tokens, persistent=False)
        self.register_buffer("class_eot", eot, persistent=False)

    # ------------------------------------------------------------------ internals
    def _tokens(self, texts: Sequence[str]):
        """Tokens of ``texts`` (N, L) without the prompt, truncated so that the prompted
        sequence (n_ctx longer) fits the context and ends at the longest EOT."""
        bb = self.backbone
        tok = bb.tokenize(list(texts))
        ctx_len = bb.context_length
        eot = tok.argmax(dim=-1)
        if int(eot.max()) + 1 + self.n_ctx > ctx_len:
            # too long with the prompt: cut the text, keep its EOT at the last position
            keep = ctx_len - self.n_ctx
            tok = tok[:, :keep].clone()
            long = eot >= keep
            tok[long, keep - 1] = bb.tokenize([""])[0].max()  # the EOT id
            eot = tok.argmax(dim=-1)
        L = int(eot.max()) + 1
        return tok[:, :L], eot + self.n_ctx

    def _forward_tokens(self, tokens: torch.Tensor, eot: torch.Tensor) -> torch.Tensor:
        model = self.backbone.model
        emb = model.token_embedding(tokens)                  # (N, L, W): SOT, words, EOT, pad
        n = tokens.shape[0]
        ctx = self.ctx.to(emb.dtype).unsqueeze(0).expand(n, -1, -1)
        x = torch.cat([emb[:, :1], ctx, emb[:, 1:]], dim=1)  # (N, L + n_ctx, W)
        return run_text_tower(model, x, eot, normalize=True)

    # ------------------------------------------------------------------ API
    def forward(self) -> torch.Tensor:
        """Normalised text features of the class texts with the prompt, (n_classes, D)."""
        return self._forward_tokens(self.class_tokens, self.class_eot)

    def encode_with_prompt(self, texts: Sequence[str]) -> torch.Tensor:
        """Normalised features (N, D) of arbitrary texts with the learned prompt."""
        if isinstance(texts, str):
            texts = [texts]
        tokens, eot = self._tokens(texts)
        return self._forward_tokens(tokens, eot)

    def extra_repr(self) -> str:
        return f"n_ctx={self.n_ctx}, width={self.ctx.shape[1]}, classes={len(self.class_texts)}"


def logits(image_features: torch.Tensor, text_features: torch.Tensor, alpha: float = 1.0) -> torch.Tensor:
    """cos(image, text) / alpha (the paper's sim in log space)."""
    return F.normalize(image_features, dim=-1) @ F.normalize(text_features, dim=-1).t() / alpha
