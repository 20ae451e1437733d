"""Evaluation harness: deterministic episodes, lockstep batches, in-order metric."""
from __future__ import annotations

import numpy as np
import torch

from onis.envs import EVAL_TASK_IDS
from onis.evaluate import ExpertPolicy, ZeroPolicy, episode_specs, evaluate, mean_ci, summarise
from onis.evaluate.harness import BatchPolicy


def test_specs_are_deterministic_and_levels_respected():
    a = episode_specs(episodes=3, seed=1)
    b = episode_specs(episodes=3, seed=1)
    assert a == b and len(a) == 8 * 3 * 4 * 3
    assert all(s.b == 0 for s in a if s.level == "stationary")
    assert all(5 / 3 <= s.b <= 2 for s in a if s.level == "high")
    assert episode_specs(episodes=3, seed=2) != a


def test_expert_scores_high_and_zero_policy_scores_zero():
    specs = episode_specs(task_ids=EVAL_TASK_IDS[:1], Ks=(2,), levels=("high",), episodes=2)
    res = evaluate(ExpertPolicy(), specs, batch=2, progress=False)
    assert [r.score for r in res] == [1.0, 1.0] and all(r.success for r in res)
    res0 = evaluate(ZeroPolicy(), specs[:1], env_kwargs={"max_steps_per_subtask": 20}, progress=False)
    assert res0[0].score == 0.0 and res0[0].steps == 40


class _WrongOrderExpert(BatchPolicy):
    """Runs the expert of the task with its first two subtasks swapped."""

    def reset(self, envs, specs):
        from onis.envs import Expert, MultiStageMetaWorld

        self.shadow = []
        for env, sp in zip(envs, specs):
            sub = list(sp.subtasks)
            sub[0], sub[1] = sub[1], sub[0]
            sh = MultiStageMetaWorld(subtasks=sub)
            sh.reset(seed=sp.seed)
            self.shadow.append((sh, Expert(sh)))
        self.sh_obs = [None] * len(envs)

    def act(self, obs, infos, alive):
        out = np.zeros((len(obs), 4), dtype=np.float32)
        for k in np.flatnonzero(alive):
            sh, ex = self.shadow[k]
            o, i = sh._obs(), sh._info()
            out[k] = ex.act(o, i)
            sh.step(out[k]) if not sh._needs_reset else None
        return out


def test_metric_counts_only_in_order_subtasks():
    specs = episode_specs(task_ids=EVAL_TASK_IDS[:1], Ks=(2,), levels=("stationary",), episodes=1)
    res = evaluate(_WrongOrderExpert(), specs, progress=False)
    # the second subtask was done first: only one of the two counts, in order
    assert res[0].completed <= 1 and res[0].score <= 0.5


def test_summary_and_interval():
    m, lo, hi = mean_ci([1, 0, 1, 1])
    assert m == 0.75 and 0 <= lo < m < hi <= 1
    specs = episode_specs(task_ids=EVAL_TASK_IDS[:1], Ks=(1,), levels=("stationary", "low"), episodes=2)
    rows = summarise(evaluate(ExpertPolicy(), specs, progress=False))
    assert [(r["K"], r["level"]) for r in rows] == [(1, "low"), (1, "stationary")]
    assert all(r["episodes"] == 2 and r["score"] == 1.0 for r in rows)


class _StepDecoder(torch.nn.Module):
    """Fires (p = 1) on the steps listed, counting calls: a stand-in for Phi_dec."""

    def __init__(self, fire_at):
        super().__init__()
        self.fire_at, self.calls = set(fire_at), 0

    def prob(self, s0, st, z):
        p = torch.tensor([1.0 if self.calls in self.fire_at else 0.0] * len(st))
        self.calls += 1
        return p


def test_onis_policy_follows_algorithm2_switching_and_acts():
    from onis.dynamics.train import TransferConfig, train_transfer
    from onis.evaluate.onis_policy import OnISPolicy
    from onis.evaluate.harness import run_cell
    from tests.test_dynamics import _episodes

    torch.set_num_threads(1)
    eps = [type(e)(np.pad(e.states, ((0, 0), (0, 140 - e.states.shape[1]))), e.actions, e.skills)
           for e in _episodes()]
    model = train_transfer(eps, TransferConfig(steps=3, batch_size=16), progress=False)
    skill_set = np.eye(2, dtype=np.float32)
    # decoder on at calls 5-8 (one rising edge after min_steps=3) and 20-21
    pol = OnISPolicy(model, _StepDecoder(list(range(5, 9)) + [20, 21]), skill_set,
                     demo_skills=lambda sp: [0, 1, 0], min_steps=3)
    specs = episode_specs(task_ids=EVAL_TASK_IDS[:1], Ks=(2,), levels=("low",), episodes=1)
    res = run_cell(pol, specs, env_kwargs={"max_steps": 30})
    skills = [t["skill"] for t in pol.trace[0]]
    assert len(skills) == 30 and res[0].steps == 30
    assert skills[:5] == [0] * 5 and skills[5] == 1        # one switch on the rising edge ...
    assert skills[6:20] == [1] * 14                          # ... not again while it stays on
    assert skills[20] == 0 and skills[-1] == 0               # next edge: the last skill, kept
