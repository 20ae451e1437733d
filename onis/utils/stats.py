"""95% intervals of the result tables, by EPISODE (an episode is one trial: its subtasks are not
independent -- they are completed in order, and a failed one ends the episode).

* :func:`mean_interval`: the mean per-episode score (subtasks completed in order / K) of a cell
  with a percentile bootstrap over the episodes (``scipy.stats.bootstrap``, :data:`RESAMPLES`
  resamples, seed :data:`SEED`).  Where every episode scores 0 or 1 (a success rate), or every
  episode scores the same (the bootstrap has nothing to resample), the exact Clopper-Pearson
  interval on the episodes instead: x = the sum of the scores out of n episodes, from the beta
  quantiles (for a fractional x, the bound of a Bernoulli mean, the widest a mean of [0, 1]
  scores can spread), so a cell of 24 zeros is [0, 14.2], never [0, 0].
* :func:`paired_interval`: the mean difference of two runs on the SAME episodes (same seeds),
  a paired percentile bootstrap over the episodes.  Where the two runs score every episode the
  same, +- the Clopper-Pearson upper bound on the share of episodes where they differ (0 of n: a
  difference moves the mean by at most that share); where every difference is the same non-zero
  value, the Clopper-Pearson interval of the differences mapped onto [0, 1] ((d + 1) / 2) and back.

* :func:`seeds_interval`: a cell of several training seeds (the same episodes, one run per seed):
  the mean of the seeds' means with a two-level percentile bootstrap (seeds resampled, then the
  episodes; :data:`RESAMPLES` resamples, seed :data:`SEED`), so the interval carries the
  seed-to-seed spread as well as the episodes'.  Every seed runs the same episodes, so a resample
  draws one set of episode indices for all its seeds (``runs[j][i]``: episode i of seed j).  Where every episode of
  every seed scores the same, the Clopper-Pearson interval on the pooled episodes.

No interval is ever zero-wide; :data:`INTERVAL_METHOD` names the method (``metrics.json``
``interval_method``, the tables' legends).
"""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np

CONFIDENCE = 0.95
RESAMPLES = 10_000
SEED = 0
INTERVAL_METHOD = (f"{100 * CONFIDENCE:.0f}% interval by episode: percentile bootstrap of the mean per-episode "
                   f"score over the episodes (scipy.stats.bootstrap, {RESAMPLES:,} resamples, seed {SEED}); exact "
                   "Clopper-Pearson on the episodes where every episode scores 0 or 1 or all score the same; "
                   "paired differences: paired bootstrap over the shared episodes; a cell of several training "
                   "seeds: the mean of the seeds' means, two-level percentile bootstrap (seeds, then episodes "
                   "within each)")


def clopper_pearson(x: float, n: int, confidence: float = CONFIDENCE) -> tuple[float, float]:
    """Exact (Clopper-Pearson) interval of a proportion: ``x`` successes of ``n`` trials (``x`` may
    be fractional: the sum of n scores in [0, 1]); ``n = 0``: (nan, nan)."""
    from scipy.stats import beta

    n = int(n)
    if n == 0:
        return math.nan, math.nan
    if not -1e-9 <= x <= n + 1e-9:
        raise ValueError(f"clopper_pearson: need 0 <= x <= n, got x = {x}, n = {n}")
    x = min(max(float(x), 0.0), float(n))
    a = (1.0 - confidence) / 2
    lo = 0.0 if x <= 0 else float(beta.ppf(a, x, n - x + 1))
    hi = 1.0 if x >= n else float(beta.ppf(1 - a, x + 1, n - x))
    return lo, hi


def bootstrap_interval(data: tuple, statistic, paired: bool) -> tuple[float, float]:
    """The seeded percentile bootstrap of every interval here (``statistic(*arrays, axis)``,
    vectorised; ``paired``: the arrays resampled with the same indices)."""
    from scipy.stats import bootstrap

    res = bootstrap(data, statistic, paired=paired, vectorized=True, n_resamples=RESAMPLES, method="percentile",
                    confidence_level=CONFIDENCE, rng=np.random.default_rng(SEED))
    return float(res.confidence_interval.low), float(res.confidence_interval.high)


def _degenerate(x: np.ndarray) -> bool:
    return bool(np.all(x == x[0]) or np.all((x == 0) | (x == 1)))


def mean_interval(scores: Sequence[float]) -> tuple[float, float, float]:
    """(mean, low, high) of per-episode scores in [0, 1] (module docstring); no episodes: nans."""
    s = np.asarray(scores, dtype=float)
    if len(s) == 0:
        return math.nan, math.nan, math.nan
    if ((s < -1e-9) | (s > 1 + 1e-9)).any():
        raise ValueError("mean_interval: every score must lie in [0, 1]")
    m = float(s.mean())
    if len(s) == 1 or _degenerate(s):
        lo, hi = clopper_pearson(float(s.sum()), len(s))
    else:
        lo, hi = bootstrap_interval((s,), lambda x, axis=-1: np.mean(x, axis=axis), paired=False)
    return m, max(0.0, min(lo, m)), min(1.0, max(hi, m))


def seeds_interval(runs: Sequence[Sequence[float]]) -> tuple[float, float, float]:
    """(mean of the seeds' mean scores, low, high) of a cell with one run per training seed
    (``runs[j]``: seed j's per-episode scores in [0, 1]; module docstring); one seed:
    :func:`mean_interval`; no episodes: nans."""
    arrs = [np.asarray(r, dtype=float) for r in runs if len(r)]
    if not arrs:
        return math.nan, math.nan, math.nan
    if len(arrs) == 1:
        return mean_interval(arrs[0])
    key = tuple(a.tobytes() for a in arrs)
    if key not in _SEEDS_CACHE:   # the report asks for the same cell from several tables
        _SEEDS_CACHE[key] = _seeds_interval(arrs)
    return _SEEDS_CACHE[key]


_SEEDS_CACHE: dict = {}


def _seeds_interval(arrs: list) -> tuple[float, float, float]:
    pooled = np.concatenate(arrs)
    if ((pooled < -1e-9) | (pooled > 1 + 1e-9)).any():
        raise ValueError("seeds_interval: every score must lie in [0, 1]")
    m = float(np.mean([a.mean() for a in arrs]))
    if np.all(pooled == pooled[0]):
        lo, hi = clopper_pearson(float(pooled.sum()), len(pooled))
    else:
        rng = np.random.default_rng(SEED)
        S, n = len(arrs), {len(a) for a in arrs}
        if len(n) == 1:   # the same episodes for every seed: one episode draw per resample, shared
            idx = rng.integers(0, n.pop(), size=(RESAMPLES, 1, len(arrs[0])))
            inner = np.stack([a[idx].mean(-1) for a in arrs]).repeat(S, axis=2)
        else:             # (not the pipeline's case) each seed's episodes drawn on their own
            inner = np.stack([a[rng.integers(0, len(a), size=(RESAMPLES, S, len(a)))].mean(-1) for a in arrs])
        pick = rng.integers(0, S, size=(RESAMPLES, S))   # the seeds of each resample
        stat = inner[pick, np.arange(RESAMPLES)[:, None], np.arange(S)[None]].mean(-1)
        a = (1.0 - CONFIDENCE) / 2
        lo, hi = (float(v) for v in np.quantile(stat, [a, 1 - a]))
    return m, max(0.0, min(lo, m)), min(1.0, max(hi, m))


def paired_interval(a: Sequence[float], b: Sequence[float]) -> tuple[float, float, float]:
    """(mean of a - b, low, high) over episodes shared by two runs (``a[i]``, ``b[i]``: episode i's
    scores in [0, 1]); no episodes: nans."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.shape != b.shape:
        raise ValueError(f"paired_interval: {a.shape} vs {b.shape} episodes")
    if len(a) == 0:
        return math.nan, math.nan, math.nan
    d = a - b
    m = float(d.mean())
    if np.all(d == 0):
        hi = clopper_pearson(0, len(d))[1]
        lo = -hi
    elif len(d) == 1 or np.all(d == d[0]):
        lo, hi = clopper_pearson(float(((d + 1) / 2).sum()), len(d))
        lo, hi = 2 * lo - 1, 2 * hi - 1
    else:
        lo, hi = bootstrap_interval((a, b), lambda x, y, axis=-1: np.mean(x - y, axis=axis), paired=True)
    return m, max(-1.0, min(lo, m)), min(1.0, max(hi, m))


def method_of(scores: Sequence[float], seeds: int = 1) -> str:
    """``clopper_pearson``, ``bootstrap`` or (``seeds`` > 1) ``two_level_bootstrap``: which one
    :func:`mean_interval` / :func:`seeds_interval` used on these (pooled) scores."""
    s = np.asarray(scores, dtype=float)
    if seeds > 1:
        return "clopper_pearson" if len(s) <= 1 or np.all(s == s[0]) else "two_level_bootstrap"
    return "clopper_pearson" if len(s) <= 1 or _degenerate(s) else "bootstrap"
