"""The paper's second claim, measured: how far each method falls from stationary to high
non-stationarity in Tables 1/2 (table ``drop``), and whether the baselines fall more than OnIS.

Per (modality, K, method), from the per-episode scores of the Tables 1/2 evaluations:

* **drop** = mean score at ``high`` minus mean score at ``stationary`` (points; negative: it falls).
  The two levels hold different episodes (each level's dynamics and seeds are drawn apart,
  :func:`onis.evaluate.harness.episode_specs`), so its interval resamples the two levels' episodes.
* **vs <reference>** = the method's drop minus the reference method's (S-OnIS; negative: the method
  falls more).  Every method runs the SAME seeded episodes (same specs), so this difference is
  paired: each resample draws episode indices and takes them for both methods.

Intervals: percentile bootstrap (``scipy.stats.bootstrap``, :data:`RESAMPLES` resamples, seed
:data:`SEED`) over episodes; 95%.  Where every array holds one value (the bootstrap has nothing to
resample), the interval arithmetic of each array's exact Clopper-Pearson interval instead
(:func:`onis.utils.stats.clopper_pearson`), so no interval is zero-wide.
"""
from __future__ import annotations

import numpy as np

from onis.constants import MODALITIES
from onis.utils.stats import RESAMPLES, SEED, bootstrap_interval, clopper_pearson

REFERENCE = "S-OnIS"
LOW, HIGH = "stationary", "high"


def _scores(rec: dict, K: int, level: str) -> dict:
    """{(task_id, episode): score} of a method's records at (K, level)."""
    return {(r["task_id"], r["episode"]): float(r["score"]) for r in rec if int(r["K"]) == K and r["level"] == level}


def _ci(data: tuple, signs: tuple) -> tuple[float, float]:
    """Interval (points) of 100 sum_i signs[i] mean(data[i]), the arrays resampled together."""
    if min(len(d) for d in data) < 2:
        return float("nan"), float("nan")

    def statistic(*arrays, axis=-1):
        return 100 * sum(s * np.mean(a, axis) for s, a in zip(signs, arrays))

    if all(np.all(d == d[0]) for d in data):   # nothing to resample: each array's exact interval
        bounds = [clopper_pearson(float(np.sum(d)), len(d)) for d in data]
        return (100 * sum(s * (lo if s > 0 else hi) for s, (lo, hi) in zip(signs, bounds)),
                100 * sum(s * (hi if s > 0 else lo) for s, (lo, hi) in zip(signs, bounds)))
    return bootstrap_interval(data, statistic, paired=True)


def drop(records: list, K: int) -> dict | None:
    """A method's drop at K (points) with its interval; None without both levels."""
    lo, hi = _scores(records, K, LOW), _scores(records, K, HIGH)
    if not lo or not hi:
        return None
    n = min(len(lo), len(hi))   # the levels' episodes are independent: resample them as (high_i, stationary_i)
    h, s = np.array(list(hi.values())[:n]), np.array(list(lo.values())[:n])
    ci = _ci((h, s), (1, -1))
    return {"stationary": 100 * float(np.mean(list(lo.values()))), "high": 100 * float(np.mean(list(hi.values()))),
            "drop": 100 * (float(np.mean(list(hi.values()))) - float(np.mean(list(lo.values())))),
            "ci": ci, "episodes": (len(lo), len(hi))}


def drop_vs(records: list, reference: list, K: int) -> dict | None:
    """The method's drop minus the reference's at K (points), paired over their shared episodes."""
    arrays = []
    for level in (HIGH, LOW):
        a, b = _scores(records, K, level), _scores(reference, K, level)
        keys = sorted(set(a) & set(b))
        if not keys:
            return None
        arrays.append((np.array([a[k] for k in keys]), np.array([b[k] for k in keys])))
    n = min(len(arrays[0][0]), len(arrays[1][0]))
    (mh, rh), (ms, rs) = ((x[:n], y[:n]) for x, y in arrays)

    full = 100 * ((arrays[0][0].mean() - arrays[1][0].mean()) - (arrays[0][1].mean() - arrays[1][1].mean()))
    return {"diff": float(full), "ci": _ci((mh, rh, ms, rs), (1, -1, -1, 1)), "episodes": n}


def _fmt(x: float, ci: tuple) -> str:
    z = lambda v: round(float(v), 1) + 0.0  # noqa: E731  (no "-0.0")
    if np.isnan(ci[0]):
        return f"{z(x):+.1f}"
    return f"{z(x):+.1f} [{z(ci[0]):+.1f}, {z(ci[1]):+.1f}]"


def drop_table(results: dict, reference: str = REFERENCE) -> tuple[str, dict]:
    """The ``drop`` table of tables.md and its numbers ``{modality: {method: {K: {...}}}}``, from
    :func:`onis.report.oneshot.load_results`' output (the Tables 1/2 evaluations)."""
    out = ["## Drop under non-stationarity (ours; the paper's claim that the baselines fall more than OnIS)", "",
           f"Per method and K, on the main training seed's episodes (the pairing needs one run per method): the mean "
           f"success at `{LOW}` and `{HIGH}` (Tables 1/2), the drop (high minus stationary, "
           f"points) and the drop minus {reference}'s (negative: the method falls more than {reference}). 95% "
           f"percentile-bootstrap intervals over episodes ({RESAMPLES:,} resamples, seed {SEED}); the comparison with "
           f"{reference} is paired (every method runs the same seeded episodes).", "",
           f"| modality | K | method | {LOW} | {HIGH} | drop | drop − {reference}'s |", "|---|---|---|---:|---:|---:|---:|"]
    numbers: dict = {}
    for modality in MODALITIES:
        methods = sorted(m for (mod, m) in results if mod == modality)
        if not methods:
            continue
        ref = results.get((modality, reference))
        methods = ([reference] if ref else []) + [m for m in methods if m != reference]
        Ks = sorted({K for m in methods for (K, _) in results[(modality, m)]["rows"]})
        for K in Ks:
            for m in methods:
                rec = results[(modality, m)]["records"]
                d = drop(rec, K)
                if d is None:
                    continue
                vs = drop_vs(rec, ref["records"], K) if ref and m != reference else None
                numbers.setdefault(modality, {}).setdefault(m, {})[K] = {**d, "vs_reference": vs}
                out.append(f"| {modality} | {K} | {m} | {d['stationary']:.1f} | {d['high']:.1f} | {_fmt(d['drop'], d['ci'])} | "
                           f"{'–' if vs is None else _fmt(vs['diff'], vs['ci'])} |")
    return "\n".join(out) + "\n", numbers
