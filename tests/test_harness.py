"""Evaluation harness: deterministic episodes, lockstep batches, in-order metric."""
from __future__ import annotations

import numpy as np
import pytest
import torch

from onis.envs import EVAL_TASK_IDS
from onis.evaluate import ExpertPolicy, ZeroPolicy, episode_specs, evaluate, mean_ci, summarise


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


def _drive(env, stage, obs, info, until, max_steps, log):
    """Step ``env`` with the real scripted expert doing subtask ``stage`` of the task (which
    need not be the env's current stage) until ``until(env, info)``; the env's progress
    count after every step goes to ``log``.  Returns (obs, info, the phase's counts)."""
    from onis.envs import Expert

    ex = Expert(env)
    phase = []
    for _ in range(max_steps):
        obs, _, term, trunc, info = env.step(ex.act(obs, {**info, "stage": stage}))
        phase.append(info["n_completed"])
        if until(env, info) or term or trunc:
            break
    log.extend(phase)
    return obs, info, phase


def _satisfied(j):
    return lambda env, info: bool(env.task_specs[j].success_fn(env))


def _released(j):
    return lambda env, info: not env.task_specs[j].success_fn(env)


def _runs(xs):
    return [x for i, x in enumerate(xs) if i == 0 or xs[i - 1] != x]


def test_progress_counts_only_in_order_and_latches():
    """The real expert drives the env through subtasks out of order and in order; the env's
    progress count must follow the in-order, latched rule exactly."""
    from onis.envs import MultiStageMetaWorld

    # (a) task (close drawer, push button): the button first, out of order -> 0; the drawer
    #     -> 1; the button again, now at its turn -> 2 (done)
    env = MultiStageMetaWorld(subtasks=("close drawer", "push button"), max_steps=1000)
    obs, info = env.reset(seed=0)
    log = [info["n_completed"]]
    obs, info, ph = _drive(env, 1, obs, info, _satisfied(1), 300, log)
    assert _satisfied(1)(env, info) and set(ph) == {0}               # pushed out of order: not counted
    obs, info, ph = _drive(env, 0, obs, info, lambda e, i: i["n_completed"] > 0, 300, log)
    assert info["n_completed"] == 1 and list(info["subtask_success"]) == [True, False]
    assert _released(1)(env, info)                                     # the button is up again
    obs, info, ph = _drive(env, 1, obs, info, lambda e, i: False, 300, log)
    assert info["n_completed"] == 2 and info["success"] and env._needs_reset
    assert _runs(log) == [0, 1, 2]

    # (b) task (push button, close drawer): the drawer first, out of order -> 0; the button
    #     -> 1, and the drawer, still closed from before, does not count (it never became
    #     satisfied at its turn); the button springs back up (undone): still 1
    env = MultiStageMetaWorld(subtasks=("push button", "close drawer"), max_steps=1000)
    obs, info = env.reset(seed=1)
    log = [info["n_completed"]]
    obs, info, ph = _drive(env, 1, obs, info, _satisfied(1), 300, log)
    assert _satisfied(1)(env, info) and set(ph) == {0}
    obs, info, ph = _drive(env, 0, obs, info, lambda e, i: i["n_completed"] > 0, 300, log)
    assert _satisfied(0)(env, info) and _satisfied(1)(env, info)      # both satisfied now ...
    assert info["n_completed"] == 1 and list(info["subtask_success"]) == [True, False]   # ... one counts
    obs, info, ph = _drive(env, 1, obs, info, _released(0), 200, log)  # retreat: the button comes up
    assert _released(0)(env, info) and set(ph) == {1}                 # undone, still counted
    obs, info, ph = _drive(env, 1, obs, info, lambda e, i: False, 60, log)
    assert set(ph) == {1} and not info["success"]
    assert _runs(log) == [0, 1]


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


def tiny_transfer():
    """A skill-transfer model (skill dim 2) trained for 3 steps on the toy episodes, 140-d states."""
    from conftest import transfer_config
    from onis.dynamics.train import train_transfer
    from tests.test_dynamics import _episodes

    torch.set_num_threads(1)
    torch.manual_seed(0)
    eps = [type(e)(np.pad(e.states, ((0, 0), (0, 140 - e.states.shape[1]))), e.actions, e.skills)
           for e in _episodes()]
    return train_transfer(eps, transfer_config(steps=3, batch_size=16), progress=False)


def test_onis_policy_follows_algorithm2_switching_and_acts():
    from onis.evaluate.onis_policy import OnISPolicy
    from onis.evaluate.harness import run_cell

    model = tiny_transfer()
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


def test_onis_policy_switches_after_the_decoder_holds():
    """evaluation.decoder_hold: a switch once Phi_dec has been above the threshold for `hold`
    consecutive steps; a shorter run switches nothing."""
    from onis.evaluate.onis_policy import OnISPolicy
    from onis.evaluate.harness import run_cell

    model = tiny_transfer()
    skill_set = np.eye(2, dtype=np.float32)
    pol = OnISPolicy(model, _StepDecoder(list(range(5, 9)) + [20, 21]), skill_set,
                     demo_skills=lambda sp: [0, 1, 0], min_steps=3, hold=3)
    specs = episode_specs(task_ids=EVAL_TASK_IDS[:1], Ks=(2,), levels=("low",), episodes=1)
    run_cell(pol, specs, env_kwargs={"max_steps": 30})
    skills = [t["skill"] for t in pol.trace[0]]
    assert skills[:7] == [0] * 7 and skills[7:] == [1] * 23   # third step on: the switch; 20-21 too short
    assert [t["k"] for t in pol.trace[0]][7] == 1
    with pytest.raises(ValueError, match="hold"):
        OnISPolicy(model, _StepDecoder([]), skill_set, demo_skills=lambda sp: [0], hold=0)


def test_pooled_environments_are_retargeted_and_bounded_by_the_batch():
    """A pool reuses its environments for every task (``set_subtasks``): it never holds more than
    one batch of them, and an episode on a reused environment retargeted from another task is the
    episode a fresh environment gives (the same steps and observations)."""
    from onis.envs import MultiStageMetaWorld
    from onis.evaluate.harness import EnvPool, run_cell

    specs = episode_specs(task_ids=EVAL_TASK_IDS[:3], Ks=(1, 2), levels=("high",), episodes=2)
    pool = EnvPool({})
    fresh = [MultiStageMetaWorld(subtasks=s.subtasks) for s in specs]
    got, want = [], []
    for i in range(0, len(specs), 2):   # batches of two, tasks and K changing between them
        ch = specs[i:i + 2]
        envs = pool.take(ch)
        assert [tuple(e.subtasks) for e in envs] == [s.subtasks for s in ch]
        got += [(r.steps, r.completed) for r in run_cell(ExpertPolicy(), ch, None, envs)]
        pool.give(envs)
        assert len(pool) <= 2
        want += [(r.steps, r.completed) for r in run_cell(ExpertPolicy(), ch, None, fresh[i:i + 2])]
    assert got == want and sum(c for _, c in got) == sum(s.K for s in specs)   # the expert does them all
    env = pool.take(specs[:1])[0]
    env.set_subtasks(specs[-1].subtasks)
    a = env.reset(seed=5)[0]
    b = MultiStageMetaWorld(subtasks=specs[-1].subtasks).reset(seed=5)[0]
    np.testing.assert_array_equal(a, b)
    assert env.max_steps == env.max_steps_per_subtask * len(specs[-1].subtasks)
    with pytest.raises(ValueError, match="unknown subtask"):
        env.set_subtasks(("fly away",))
