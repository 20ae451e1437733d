"""Pretrained word knowledge for the closed-vocabulary domain text tower (onis.clip.word_knowledge;
table:novellanguage): out-of-vocabulary words mapped or dropped, clause structure and
every training instruction untouched, the identity where it does not apply."""
from __future__ import annotations

import types

import numpy as np
import pytest

from onis.clip.word_knowledge import WordMapper, domain_vocabulary, instruction_rewriter
from onis.data.instructions import split_clauses, training_instructions, variant_instruction

SUBTASKS = ("slide puck", "close drawer", "push button", "open door")


def _fake_embed(table):
    """Unit vectors by a lookup table (unknown words: orthogonal to everything)."""
    dim = 8

    def embed(words):
        out = []
        for w in words:
            v = np.zeros(dim, np.float32)
            for i, x in enumerate(table.get(w, ())):
                v[i] = x
            if not v.any():
                v[-1] = 1.0
            out.append(v / np.linalg.norm(v))
        return np.stack(out)

    return embed


def test_mapper_replaces_near_words_drops_far_ones_and_keeps_clauses():
    table = {"close": (1, 0), "drawer": (0, 1), "shut": (0.8, 0.6), "red": (0.2, 0.1, 1.0)}
    m = WordMapper(["close", "drawer", "the"], threshold=0.5, embed=_fake_embed(table))
    assert m.word("shut") == "close" and m.word("red") is None and m.word("drawer") == "drawer"
    assert m("shut the red drawer") == "close the drawer"
    assert m("Shut the drawer, then close the drawer") == "close the drawer, then close the drawer"
    assert m("red") == "red"                        # nothing left of a clause: it stays as it was


def test_real_wordllama_on_the_domain_vocabulary():
    pytest.importorskip("wordllama")
    vocab = domain_vocabulary(SUBTASKS)
    assert {"shut", "press", "red", "black"}.isdisjoint(vocab)      # the grammar bans the variants' words
    m = WordMapper(vocab, threshold=0.3)
    assert m.word("shut") in {"close", "closed", "closes", "closing"}
    assert m.word("press") in {"push", "pushes", "pushing", "pushed"}
    assert m.word("red") is None and m.word("green") is None        # colours: no vocabulary word is near
    text = variant_instruction(("close drawer", "push button"), "modifier_extension")
    assert m(text) == "close the drawer, then push the button"
    assert len(split_clauses(m(variant_instruction(SUBTASKS, "verbose_instruction")))) == 4


def test_training_instructions_are_never_rewritten():
    vocab = domain_vocabulary(SUBTASKS)
    m = WordMapper(vocab, threshold=0.3, embed=_fake_embed({}))      # any OOV word would be dropped
    checked = [t for t in training_instructions() if set(t.replace(",", " ").split()) <= vocab | {"then"}]
    assert len(checked) >= 4 + 24                  # the four subtasks and every order of them
    for t in checked:
        assert m(t) == t


def test_rewriter_is_the_identity_where_it_does_not_apply():
    none = types.SimpleNamespace(kind="none", threshold=0.3)
    wl = types.SimpleNamespace(kind="wordllama", threshold=0.3)
    assert instruction_rewriter(none, "results/clip/backbone.json")("shut the drawer") == "shut the drawer"
    for spec in ("openai", "random", None):                         # an open vocabulary / no backbone
        assert instruction_rewriter(wl, spec)("shut the drawer") == "shut the drawer"


def test_word_knowledge_params_are_validated():
    from onis.config import load_config
    from onis.spec import ConfigError

    assert load_config("params.yaml", "quick").word_knowledge.kind == "none"
    with pytest.raises(ConfigError, match="word_knowledge.kind"):
        load_config("params.yaml", "quick", overrides={"word_knowledge.kind": "glove"})
