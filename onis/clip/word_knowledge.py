"""Pretrained word knowledge for a text tower with a closed vocabulary (ours; table:novellanguage).

The offline ``domain`` backbone's text tower was trained on its caption grammar only
(:mod:`onis.clip.domain`), which by construction never holds a word of the held-out instruction
variants ("shut", "press", colours, ...): such a word reaches the tower as an untrained token
embedding.  The paper's CLIP has seen them in 400M captions.  Params ``word_knowledge``
(``kind: wordllama``) give the domain backbone that knowledge from a pretrained word-embedding
model that ships inside its wheel (WordLlama, MIT: the token embeddings of an LLM distilled into a
256-d static model; no download): every word of an instruction that is not in the backbone's
vocabulary is replaced by the vocabulary word nearest to it in WordLlama's space when their cosine
similarity is at least ``word_knowledge.threshold``, and dropped otherwise.  Clause by clause
(:func:`onis.data.instructions.split_clauses`), so the clause structure the S-OnIS language path
reads survives.  In-vocabulary text is unchanged, so the training instructions are never touched;
a backbone with an open vocabulary (``openai``, ``random``) is left alone.

``threshold`` 0.3 is set a priori (before any evaluation ran with it), from WordLlama's similarity
scale: unrelated words score about 0.1 against the vocabulary (colours: <= 0.14), near-synonyms 0.3
to 0.6 ("shut" -> "closed" 0.57, "press" -> "pushing" 0.38).
"""
from __future__ import annotations

import functools
import logging
from typing import Callable, Iterable

import numpy as np

from onis.clip.domain import captions, words

log = logging.getLogger(__name__)


@functools.lru_cache(maxsize=1)
def wordllama():
    """The WordLlama model of the installed wheel (its weights and tokenizer are package data;
    loading never downloads)."""
    from pathlib import Path

    import wordllama as wl

    return wl.WordLlama.load(cache_dir=Path(wl.__file__).parent, disable_download=True)


class WordMapper:
    """``mapper(text) -> text``: out-of-vocabulary words replaced by their nearest vocabulary
    word (cosine >= ``threshold``) or dropped; ``embed(list[str]) -> (n, d)`` unit rows."""

    def __init__(self, vocabulary: Iterable[str], threshold: float, embed: Callable | None = None):
        self.vocabulary = sorted(set(vocabulary))
        if not self.vocabulary:
            raise ValueError("WordMapper: empty vocabulary")
        self.threshold = float(threshold)
        self._embed = embed or (lambda ws: wordllama().embed(ws, norm=True))
        self._V = np.asarray(self._embed(self.vocabulary), dtype=np.float32)
        self._known = frozenset(self.vocabulary)
        self._memo: dict[str, str | None] = {}

    def word(self, w: str) -> str | None:
        """The vocabulary word for ``w`` (itself when known; None: dropped)."""
        if w in self._known:
            return w
        if w not in self._memo:
            s = self._V @ np.asarray(self._embed([w]), dtype=np.float32)[0]
            i = int(np.argmax(s))
            self._memo[w] = self.vocabulary[i] if float(s[i]) >= self.threshold else None
            log.info("word knowledge: %r -> %s (nearest %r, cosine %.2f)", w, repr(self._memo[w]) if self._memo[w]
                     else "dropped", self.vocabulary[i], float(s[i]))
        return self._memo[w]

    def clause(self, text: str) -> str:
        out = [m for m in (self.word(w) for w in words(text)) if m]
        return " ".join(out) if out else text

    def __call__(self, text: str) -> str:
        from onis.data.instructions import EPISODE_SEPARATOR, split_clauses

        return EPISODE_SEPARATOR.join(self.clause(c) for c in split_clauses(text))


def backbone_vocabulary(backbone_spec) -> frozenset[str] | None:
    """The words a ``domain`` backbone's text tower was trained on (its caption grammar for the
    subtasks of its checkpoint, and their canonical instructions); None for an open vocabulary."""
    from onis.clip.backbone import _read_spec

    rec = _read_spec(backbone_spec)
    if rec.get("name") != "domain":
        return None
    import torch

    meta = torch.load(rec["weights_path"], map_location="cpu", weights_only=True).get("meta", {})
    return domain_vocabulary(meta.get("subtasks") or [])


def domain_vocabulary(subtasks) -> frozenset[str]:
    """The words of the domain caption grammar for ``subtasks`` and of their canonical instructions."""
    from onis.data.instructions import subtask_instruction

    return frozenset(w for s in subtasks for c in (*captions(s), subtask_instruction(s)) for w in words(c))


def instruction_rewriter(wk, backbone_spec) -> Callable[[str], str]:
    """What the evaluation applies to an instruction before the text tower: params
    ``word_knowledge`` (``kind: none`` -> the identity) for the backbone of ``backbone_spec``."""
    if wk.kind == "none":
        return lambda text: text
    vocab = backbone_vocabulary(backbone_spec) if backbone_spec else None
    if vocab is None:
        log.info("word knowledge %s: the backbone's vocabulary is open; instructions left as they are", wk.kind)
        return lambda text: text
    return WordMapper(vocab, wk.threshold)
