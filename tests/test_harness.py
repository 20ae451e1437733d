"""Evaluation harness: deterministic episodes, lockstep batches, in-order metric."""
from __future__ import annotations

import numpy as np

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
