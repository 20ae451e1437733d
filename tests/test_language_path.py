"""The S-OnIS language path goes through the learned encoder: clauses by
separators only, the prompted text tower, the nearest learned skill -- never a lookup of
subtask names."""
from __future__ import annotations

import numpy as np
import pytest
import torch

from onis.data.instructions import parse_instruction, split_clauses

NAMES = ["slide puck", "close drawer", "push button", "open door"]


def test_clauses_are_split_by_separators_only():
    assert split_clauses("slide puck, then close drawer, then push button, then open door") == NAMES
    # words no parser knows survive untouched: nothing is looked up
    assert split_clauses("Wibble the frob; after that zork it and finally blorp.") == \
        ["wibble the frob", "zork it", "blorp"]
    with pytest.raises(ValueError):
        split_clauses(" , then ")


def _s_onis(perm):
    """S-OnIS whose learned skill i is the prompted embedding of instruction NAMES[perm[i]]:
    the learned encoder then maps clause NAMES[j] to skill perm^-1[j], unlike a name lookup."""
    clip = pytest.importorskip("onis.clip")
    from onis.skills.s_onis import SOnIS

    bb = clip.load_backbone({"name": "random"})
    torch.manual_seed(0)
    theta = torch.randn(4, bb.text_width) * 0.02
    enc = SOnIS(z_L=np.zeros((4, bb.embed_dim), np.float32), skill_names=list(NAMES), instructions=list(NAMES),
                H=30, theta_p=theta)
    text = enc.text_encoder(bb)
    enc.z_L = text([NAMES[k] for k in perm])
    return enc, text, bb


def test_language_skills_come_from_the_encoder_not_from_the_names():
    perm = [2, 3, 0, 1]                       # skill 0 holds "push button"'s embedding, ...
    enc, text, _ = _s_onis(perm)
    instr = "slide puck, then open door"
    lookup = [NAMES.index(n) for n in parse_instruction(instr)]
    learned = enc.encode_language(instr, text)
    assert lookup == [0, 3]
    assert learned == [perm.index(0), perm.index(3)] == [2, 1]
    # the identity encoder agrees with the names, so the test above is about the path, not luck
    enc_id, text_id, _ = _s_onis([0, 1, 2, 3])
    assert enc_id.encode_language(instr, text_id) == lookup


def test_agent_language_demo_uses_the_learned_encoder():
    """OnISAgent's language demonstration -> the S-OnIS encoder's clause skills."""
    from onis.clip.text import TextEmbedder
    from onis.evaluate.agent import DemoContext, OnISAgent

    perm = [1, 0, 3, 2]
    enc, _, bb = _s_onis(perm)
    agent = object.__new__(OnISAgent)          # no transfer model needed for the skill sequence
    agent.encoder, agent.enc, agent._s_text = "s_onis", enc, None
    agent.text_embedding = TextEmbedder(None)
    agent.text_embedding._bb = bb
    seq = agent.skill_sequence(DemoContext("language", instruction="push button, then close drawer"))
    assert seq == [perm.index(2), perm.index(1)] == [3, 0]


def test_decoding_selection_scores_candidates_on_the_given_demos():
    """The validation-split selection: the rule picks the candidate with the best sequence match."""
    from onis.skills import evaluate as ev
    from onis.skills.s_onis import SOnIS

    g = np.random.default_rng(0)
    D, run = 8, 40
    z_L = np.eye(4, D, dtype=np.float32)
    enc = SOnIS(z_L=z_L, skill_names=list(NAMES), instructions=list(NAMES), H=1)

    class _Ep:   # a demonstration with ground truth 2, 0, 3, 1 and noisy frame embeddings
        def __init__(self, k):
            self.key, self.subtasks, self.length = f"demo_{k}", [NAMES[i] for i in (2, 0, 3, 1)], 4 * run
            self.ids = np.repeat(np.arange(4), run)

        def load(self, keys):
            return {"subtask_ids": self.ids}

    class _Emb:
        def frames(self, key):
            gt = np.repeat([2, 0, 3, 1], run)
            fe = z_L[gt] + 0.9 * g.normal(size=(len(gt), D)).astype(np.float32)
            return fe, np.arange(len(gt))

    rows = ev.decoding_selection(enc, [_Ep(0), _Ep(1)], _Emb(), list(NAMES), ["argmax", "sticky"], [0.0, 2.0])
    assert [(r["sequence"], r["switch_penalty"]) for r in rows] == [("argmax", 0.0), ("sticky", 0.0), ("sticky", 2.0)]
    by = {(r["sequence"], r["switch_penalty"]): r for r in rows}
    assert by[("argmax", 0.0)]["sequence_match"] == by[("sticky", 0.0)]["sequence_match"] == 0.0   # flicker
    assert by[("sticky", 2.0)]["sequence_match"] == 1.0
    assert ev.best_decoding(rows) is by[("sticky", 2.0)]
    # ties go to the smaller penalty
    assert ev.best_decoding([{**by[("sticky", 2.0)], "switch_penalty": 5.0}, by[("sticky", 2.0)]]) is by[("sticky", 2.0)]
