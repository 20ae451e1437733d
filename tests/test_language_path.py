"""The S-OnIS language path goes through the learned encoder (issue 10): clauses by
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
    from onis.evaluate.agent import DemoContext, OnISAgent, TextEmbedder

    perm = [1, 0, 3, 2]
    enc, _, bb = _s_onis(perm)
    agent = object.__new__(OnISAgent)          # no transfer model needed for the skill sequence
    agent.encoder, agent.enc, agent._s_text = "s_onis", enc, None
    agent.text_embedding = TextEmbedder(None)
    agent.text_embedding._bb = bb
    seq = agent.skill_sequence(DemoContext("language", instruction="push button, then close drawer"))
    assert seq == [perm.index(2), perm.index(1)] == [3, 0]
