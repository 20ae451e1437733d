"""`onis imitate`'s rollout trace, at unit level: a 2-subtask instruction through the real
front door (:func:`onis.evaluate.imitate.imitate`) and the real S-OnIS agent plumbing
(:meth:`OnISAgent.policy` -> :meth:`OnISAgent.skill_sequence` -> :class:`OnISPolicy`), with
small models built here: a briefly trained transfer model, an S-OnIS skill set z_L with a
stand-in text tower, and a skill decoder that fires on known steps.
The trace must show the demonstration's skills, in order, switched where the decoder fires."""
from __future__ import annotations

import json

import numpy as np
import torch

FIRE_AT = (20, 21, 22)   # the decoder is on at these calls (steps): one rising edge, at step 20


def _agent():
    from onis.data.instructions import parse_instruction
    from onis.envs import DEFAULT_SUBTASKS
    from onis.evaluate.agent import OnISAgent
    from onis.skills.s_onis import SOnIS
    from tests.test_harness import _StepDecoder, tiny_transfer

    transfer = tiny_transfer()   # skill dim 2
    agent = object.__new__(OnISAgent)     # the artifacts' loading skipped; everything else is the agent's
    agent.encoder = "s_onis"
    agent.transfer = transfer
    names = list(DEFAULT_SUBTASKS)        # slide puck, close drawer, push button, open door
    z_L = np.array([[1, 0], [0, 1], [-1, 0], [0, -1]], np.float32)
    agent.enc = SOnIS(z_L=z_L, skill_names=names, instructions=[], H=4)
    agent.dec = _StepDecoder(FIRE_AT)

    def text_tower(clauses):   # S-OnIS's Phi_L(.; theta_p) stand-in: a clause -> its skill's z_L row
        return np.stack([z_L[names.index(parse_instruction(c)[0])] for c in clauses])

    agent._s_text = text_tower
    agent.threshold, agent.min_steps, agent.hold = 0.5, 3, 1
    agent.H = 4
    return agent, names


def _collapse(xs):
    return [x for i, x in enumerate(xs) if i == 0 or xs[i - 1] != x]


def test_imitate_trace_switches_skills_in_the_instructions_order(tmp_path):
    from onis.config import Config, load_config
    from onis.evaluate.imitate import imitate

    torch.set_num_threads(1)
    tiny = load_config("params.yaml", profile="tiny")
    d = tiny.to_dict()
    d["env"]["max_steps_per_subtask"] = 40          # 80 steps: every frame is rendered (~0.05 s each)
    cfg = Config(d, tiny.profile, tiny.path)
    agent, names = _agent()
    out = tmp_path / "rollout.mp4"
    res = imitate(cfg, agent, instruction="slide the puck, then push the button", level="high", seed=3,
                  out=str(out), render_size=32)
    trace = [json.loads(x) for x in (tmp_path / "rollout.trace.jsonl").read_text().splitlines()]
    assert out.stat().st_size > 0 and res.trace == str(tmp_path / "rollout.trace.jsonl")
    assert res.subtasks == ["slide puck", "push button"] and res.skills == ["slide puck", "push button"]
    assert len(trace) == res.steps and [t["t"] for t in trace] == list(range(1, res.steps + 1))
    assert res.steps == 80 or res.success
    assert res.steps > FIRE_AT[-1] + 10

    # the skill changes: both skills of the instruction, in its order, switched at the decoder's edge
    seq = [t["skill_name"] for t in trace]
    assert _collapse(seq) == ["slide puck", "push button"]
    assert seq.index("push button") == FIRE_AT[0]
    assert _collapse([t["skill"] for t in trace]) == [names.index("slide puck"), names.index("push button")]
    assert all(names[t["skill"]] == t["skill_name"] for t in trace)
    # the decoder's output, the dynamics code and the progress are per-step fields
    assert [t["decoder_p"] for t in trace[:FIRE_AT[-1] + 2]] == \
        [1.0 if i in FIRE_AT else 0.0 for i in range(FIRE_AT[-1] + 2)]
    de = agent.transfer.config.dynamics_encoder
    # the code of h where psi_enc quantizes it, -1 where h is continuous (dynamics_encoder.vq: false)
    codes = range(de.codebook_size) if de.vq else (-1,)
    assert all(isinstance(t["dynamics_code"], int) and t["dynamics_code"] in codes for t in trace)
    assert all(k in t for t in trace for k in ("n_completed", "stage", "w", "action"))
    done = [t["n_completed"] for t in trace]
    assert done == sorted(done) and done[-1] == res.completed
