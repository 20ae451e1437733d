"""95% intervals of the result tables, by episode (onis.utils.stats): the exact Clopper-Pearson
interval where every episode scores 0 or 1, a seeded bootstrap over the episodes otherwise, a
paired bootstrap for differences; never zero-wide."""
from __future__ import annotations

import math

import numpy as np
import pytest

from onis.evaluate.harness import EpisodeResult, mean_ci, summarise
from onis.utils.stats import INTERVAL_METHOD, clopper_pearson, mean_interval, method_of, paired_interval


@pytest.mark.parametrize("x, n, lo, hi", [
    (0, 24, 0.0, 0.14247),       # 1 - 0.025^(1/24)
    (24, 24, 0.85753, 1.0),
    (12, 24, 0.29124, 0.70876),  # the textbook exact interval of 12/24
    (1, 10, 0.00253, 0.44502),
    (0, 1, 0.0, 0.975),
])
def test_clopper_pearson_known_cases(x, n, lo, hi):
    a, b = clopper_pearson(x, n)
    assert a == pytest.approx(lo, abs=1e-4) and b == pytest.approx(hi, abs=1e-4)


def test_clopper_pearson_never_zero_width_and_contains_the_rate():
    for n in (1, 2, 5, 24, 96):
        for x in range(n + 1):
            lo, hi = clopper_pearson(x, n)
            assert 0.0 <= lo <= x / n <= hi <= 1.0 and hi - lo > 0.0, (x, n)
    assert all(math.isnan(v) for v in clopper_pearson(0, 0))
    with pytest.raises(ValueError):
        clopper_pearson(3, 2)


def test_zero_and_one_scores_get_the_exact_interval_on_episodes():
    m, lo, hi = mean_interval([0.0] * 24)
    assert m == 0.0 and lo == 0.0 and hi == pytest.approx(0.14247, abs=1e-4)
    m, lo, hi = mean_interval([1.0] * 12 + [0.0] * 12)
    assert (lo, hi) == pytest.approx(clopper_pearson(12, 24)) and method_of([1.0, 0.0]) == "clopper_pearson"
    m, lo, hi = mean_interval([0.5] * 24)             # one value: nothing to bootstrap, still not zero-wide
    assert m == 0.5 and hi - lo > 0.3


def test_partial_scores_get_the_seeded_bootstrap_over_episodes():
    """K = 4 episodes with 0..4 subtasks done: the interval is the bootstrap's over the 24 EPISODES,
    wider than the old subtask-pooled one (96 'trials'); the same numbers every call."""
    from scipy.stats import bootstrap

    scores = np.array([0.0, 0.25, 0.5, 0.75, 1.0, 0.5] * 4)
    m, lo, hi = mean_interval(scores)
    ref = bootstrap((scores,), np.mean, n_resamples=10_000, method="percentile", rng=np.random.default_rng(0))
    assert m == pytest.approx(0.5) and method_of(scores) == "bootstrap"
    assert (lo, hi) == pytest.approx((ref.confidence_interval.low, ref.confidence_interval.high))
    se = scores.std(ddof=1) / np.sqrt(len(scores))
    assert (hi - lo) == pytest.approx(2 * 1.96 * se, rel=0.1)     # about the normal width on 24 episodes
    assert mean_interval(scores) == (m, lo, hi)
    assert all(math.isnan(v) for v in mean_interval([]))


def test_paired_differences_bootstrap_the_shared_episodes_and_never_collapse():
    a, b = [1, 0, 1, 1, 0.5, 0.25], [0, 0, 1, 0, 0.5, 0.0]
    m, lo, hi = paired_interval(a, b)
    assert m == pytest.approx(np.mean(np.subtract(a, b))) and lo < m < hi
    m, lo, hi = paired_interval([0.5] * 24, [0.5] * 24)       # the same score on every episode
    assert m == 0.0 and lo == pytest.approx(-clopper_pearson(0, 24)[1]) and hi == pytest.approx(-lo)
    m, lo, hi = paired_interval([1.0] * 24, [0.0] * 24)
    assert m == 1.0 and hi == 1.0 and 0.5 < lo < 1.0
    with pytest.raises(ValueError):
        paired_interval([1.0], [1.0, 0.0])


def _res(K, completed, level="high"):
    return EpisodeResult(task_id=1, K=K, level=level, episode=0, seed=0, m=0.0, b=0.0,
                         completed=completed, score=completed / K, success=completed == K, steps=10)


def test_summarise_rows_use_the_episode_interval_and_name_it():
    rs = [_res(2, c) for c in (0, 1, 2, 2)] + [_res(1, 0, "low")] * 5
    rows = {r["level"]: r for r in summarise(rs)}
    hi_row, low_row = rows["high"], rows["low"]
    assert hi_row["score"] == pytest.approx(np.mean([0, 0.5, 1, 1]))
    assert (hi_row["score"], hi_row["ci_low"], hi_row["ci_high"]) == mean_interval([0, 0.5, 1, 1])
    assert low_row["score"] == 0.0 and low_row["ci_low"] == 0.0
    assert low_row["ci_high"] == pytest.approx(clopper_pearson(0, 5)[1]) and low_row["ci_high"] > 0.4
    assert hi_row["ci_method"] == "bootstrap" and low_row["ci_method"] == "clopper_pearson"
    # the results JSONs' records give the same rows
    from dataclasses import asdict

    assert summarise([asdict(r) for r in rs]) == summarise(rs)
    assert mean_ci([0.0, 1.0]) == mean_interval([0.0, 1.0])


def test_table_note_names_the_method():
    from onis.report.oneshot import _CELL_NOTE, _cell

    assert INTERVAL_METHOD in _CELL_NOTE and "Wilson" not in _CELL_NOTE
    lo, hi = clopper_pearson(0, 24)
    assert _cell({"score": 0.0, "ci_low": lo, "ci_high": hi}, 50.0) == "0.0 [0, 14] (50.0)"


def test_metrics_refuse_a_zero_wide_interval():
    from onis.report.metrics import check_schema

    base = {"profile": "quick", "backbone": "b", "interval_method": INTERVAL_METHOD, "seeds": {}, "oneshot": {}, "ceiling": {},
            "unseen_stationary": {}, "episodes": {}, "paper": {},
            "intervals": {"oneshot": {}, "ceiling": {}, "unseen_stationary": {}}}
    good = {**base, "oneshot": {"S-OnIS": {"video": {"K1": {"stationary": 0.0}}}},
            "intervals": {**base["intervals"], "oneshot": {"S-OnIS": {"video": {"K1": {"stationary": [0.0, 14.25]}}}}}}
    check_schema(good)
    bad = {**good, "intervals": {**base["intervals"], "oneshot": {"S-OnIS": {"video": {"K1": {"stationary": [0.0, 0.0]}}}}}}
    with pytest.raises(ValueError, match="zero-wide"):
        check_schema(bad)
    with pytest.raises(ValueError, match="interval_method"):
        check_schema({k: v for k, v in good.items() if k != "interval_method"})
    flat = {**good, "ablations": {"v": {"cells": {}, "paired_difference": {"mean": 0.0, "ci": [0.0, 0.0], "episodes": 24}}}}
    with pytest.raises(ValueError, match="zero-wide paired"):
        check_schema(flat)


def test_seeds_interval_carries_the_spread_between_seeds():
    """Three seeds that each score every episode alike (1, 0, 1): the pooled episodes give a narrow
    interval, the two-level bootstrap one as wide as the seeds disagree; seeds that agree give
    about the one-level interval of their pooled episodes."""
    from onis.utils.stats import seeds_interval

    split = [np.ones(24), np.zeros(24), np.ones(24)]
    m, lo, hi = seeds_interval(split)
    _, plo, phi = mean_interval(np.concatenate(split))
    assert m == pytest.approx(2 / 3) and hi - lo > 2 * (phi - plo) and lo < 0.34 and hi == 1.0
    rng = np.random.default_rng(0)
    same = [rng.random(48) for _ in range(3)]
    same = [same[0]] * 3
    m, lo, hi = seeds_interval(same)
    _, plo, phi = mean_interval(same[0])
    assert m == pytest.approx(same[0].mean()) and lo == pytest.approx(plo, abs=0.03) and hi == pytest.approx(phi, abs=0.03)
    assert seeds_interval(same) == seeds_interval([s.copy() for s in same])   # seeded: the same numbers
    lo, hi = seeds_interval([np.zeros(24)] * 3)[1:]
    assert lo == 0.0 and hi == pytest.approx(clopper_pearson(0, 72)[1])       # never zero-wide
    assert seeds_interval([same[0]]) == mean_interval(same[0])                 # one seed: the episode interval


def test_cells_of_several_seeds_are_the_mean_of_the_seeds(tmp_path):
    """The report's cells with seed replicates (onis.report.oneshot.load_results): the mean of the
    seeds' means, the two-level interval, ``seeds`` counted; metrics.json's ``seeds`` block."""
    import json

    from onis.report.metrics import collect
    from onis.report.oneshot import load_results

    def write(name, score):
        eps = [{"task_id": t, "K": 1, "level": "stationary", "episode": 0, "seed": t, "score": score, "success": score == 1,
                "steps": 10} for t in range(8)]
        p = tmp_path / f"{name}.json"
        p.write_text(json.dumps({"method": "BC-Z", "modality": "language", "specs": "oneshot", "episodes": eps,
                                 "summary": summarise(eps)}))
        return str(p)

    main, reps = write("main", 1.0), [write("s1", 0.0), write("s2", 1.0)]
    one = load_results([main])[("language", "BC-Z")]
    assert one["seeds"] == 1 and one["rows"][(1, "stationary")]["score"] == 1.0
    res = load_results([main], replicates=reps)[("language", "BC-Z")]
    row = res["rows"][(1, "stationary")]
    assert res["seeds"] == 3 and row["seeds"] == 3 and row["score"] == pytest.approx(2 / 3) and row["episodes"] == 24
    assert row["ci_method"] == "two_level_bootstrap" and row["ci_low"] < 0.34
    m = collect("quick", "b", [main], reps)
    assert m["seeds"] == {"BC-Z": 3} and m["oneshot"]["BC-Z"]["language"]["K1"]["stationary"] == pytest.approx(66.67)
    assert m["episodes"]["oneshot"]["BC-Z"]["language"] == 24
