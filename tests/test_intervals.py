"""95% intervals of the one-shot tables: the Wilson score interval on the subtask count."""
from __future__ import annotations

import math

import numpy as np
import pytest

from onis.evaluate.harness import EpisodeResult, mean_ci, summarise, wilson_interval


@pytest.mark.parametrize("x, n, lo, hi", [
    (0, 24, 0.0, 0.13798),       # (z^2/n) / (1 + z^2/n)
    (24, 24, 0.86202, 1.0),
    (12, 24, 0.31427, 0.68573),  # 0.5 -+ 1.96 sqrt(1/96 + 1.96^2/2304) / (1 + 1.96^2/24)
    (1, 10, 0.01787, 0.40416),
    (0, 1, 0.0, 0.79345),
])
def test_wilson_known_cases(x, n, lo, hi):
    a, b = wilson_interval(x, n)
    assert a == pytest.approx(lo, abs=1e-4) and b == pytest.approx(hi, abs=1e-4)


def test_wilson_never_zero_width_and_contains_the_rate():
    for n in (1, 2, 5, 24, 96, 1000):
        for x in range(n + 1):
            lo, hi = wilson_interval(x, n)
            assert 0.0 <= lo <= x / n <= hi <= 1.0
            assert hi - lo > 0.0, (x, n)
    assert all(math.isnan(v) for v in wilson_interval(0, 0))
    with pytest.raises(ValueError):
        wilson_interval(3, 2)


def _res(K, completed, level="high"):
    return EpisodeResult(task_id=1, K=K, level=level, episode=0, seed=0, m=0.0, b=0.0,
                         completed=completed, score=completed / K, success=completed == K, steps=10)


def test_cell_interval_pools_the_subtasks_of_its_episodes():
    # 24 episodes of K = 1, none done: 0/24 -> [0, 0.138], not the normal approximation's [0, 0]
    m, lo, hi = mean_ci([0.0] * 24, 1)
    assert m == 0.0 and lo == 0.0 and hi == pytest.approx(0.13798, abs=1e-4)
    m, lo, hi = mean_ci([1.0] * 24, [1] * 24)
    assert m == 1.0 and hi == 1.0 and lo == pytest.approx(0.86202, abs=1e-4)
    # 6 episodes of K = 4 with 0..4 subtasks: x = 12 of n = 24 subtask trials
    scores = [0.0, 0.25, 0.5, 0.75, 1.0, 0.5]
    m, lo, hi = mean_ci(scores, 4)
    assert m == pytest.approx(0.5)
    assert (lo, hi) == pytest.approx(wilson_interval(12, 24))
    # mixed K: the point estimate stays the mean per-episode score, the interval is the normal
    # one of those scores (test_a_pooled_cell_of_several_k_contains_its_mean_score)
    m, lo, hi = mean_ci([1.0, 0.5], [1, 2])
    assert m == pytest.approx(0.75) and (lo, hi) == pytest.approx((0.75 - 1.96 * 0.25, 1.0))
    assert all(math.isnan(v) for v in mean_ci([], []))


def test_summarise_rows_use_wilson_on_the_subtask_count():
    rs = [_res(2, c) for c in (0, 1, 2, 2)] + [_res(1, 0, "low")] * 5
    rows = {r["level"]: r for r in summarise(rs)}
    hi_row, low_row = rows["high"], rows["low"]
    assert hi_row["score"] == pytest.approx(np.mean([0, 0.5, 1, 1]))
    assert (hi_row["ci_low"], hi_row["ci_high"]) == pytest.approx(wilson_interval(5, 8))
    assert low_row["score"] == 0.0 and low_row["ci_low"] == 0.0
    assert low_row["ci_high"] == pytest.approx(wilson_interval(0, 5)[1]) and low_row["ci_high"] > 0.3
    assert hi_row["ci_method"] == low_row["ci_method"] == "wilson"


def test_table_note_names_the_method():
    from onis.report.oneshot import _CELL_NOTE, _cell

    assert "Wilson score interval" in _CELL_NOTE and "normal approximation" not in _CELL_NOTE
    lo, hi = wilson_interval(0, 24)
    assert _cell({"score": 0.0, "ci_low": lo, "ci_high": hi, "ci_method": "wilson"}, 50.0) == "0.0 [0, 14] (50.0)"


def test_a_pooled_cell_of_several_k_contains_its_mean_score():
    """Episodes of K = 1 and K = 4 pooled (robustness, use cases): the subtask-weighted Wilson
    interval estimates another proportion; the interval must contain the mean score."""
    from onis.evaluate.harness import mean_ci

    scores = [1.0] * 10 + [0.25] * 10        # ten K = 1 successes, ten K = 4 episodes with 1 of 4
    Ks = [1] * 10 + [4] * 10
    m, lo, hi = mean_ci(scores, Ks)
    assert m == 0.625 and lo <= m <= hi and 0.0 <= lo and hi <= 1.0
    se = np.std(scores, ddof=1) / np.sqrt(20)
    assert lo == pytest.approx(m - 1.96 * se) and hi == pytest.approx(m + 1.96 * se)
