"""Check a run's results against the open issues' targets: reads ``results/metrics.json`` (schema in
``onis/report/metrics.py``) and, with ``--repo``, the run's job records (``.snakemake/metadata``, as
``tools/time_budget.py``) for the stage budgets; prints one line per target, ``met`` / ``MISSED`` /
``n/a`` (the number is not in the results), and exits 1 when a target is missed.

The targets are those of the issues "U-OnIS", "baselines", "long horizons" and "honest statistics"
(quick profile, the Tables 1/2 protocol).  A budget "with -j2" is estimated from the job records as
the larger of half the stages' job-minutes and their critical path (a rule's time: its longest job),
since in a full run the stages share the two cores with the rest of the DAG.

    python tools/check_targets.py --metrics results/metrics.json [--repo /path/to/run] [--json OUT]
                                  [--headline results/seeds/spread.json]
"""
from __future__ import annotations

import argparse
import fnmatch
import json
import sys
from dataclasses import asdict, dataclass
from pathlib import Path

BASELINES = ("BC-Z", "V-DT", "L-DT", "Multi-DT", "V-SPiRL", "L-SPiRL")
MODALITIES = ("video", "language")
LEVELS = ("stationary", "low", "medium", "high")
# (method, modality) -> K = 1 stationary target of the baselines issue
BASELINE_K1 = {("BC-Z", "language"): 90, ("BC-Z", "video"): 70, ("L-DT", "language"): 80,
               ("L-SPiRL", "language"): 80, ("V-SPiRL", "video"): 55, ("Multi-DT", "language"): 70,
               ("V-DT", "video"): 50}
MAIN_METHODS = ("S-OnIS", "U-OnIS", *BASELINES)


@dataclass
class Check:
    issue: str
    target: str
    value: str
    ok: bool | None  # None: not measured in these results

    @property
    def verdict(self) -> str:
        return {True: "met", False: "MISSED", None: "n/a"}[self.ok]


def _get(d, *keys):
    for k in keys:
        if not isinstance(d, dict) or k not in d:
            return None
        d = d[k]
    return d


def _fmt(x) -> str:
    return "-" if x is None else (f"{x:.1f}" if isinstance(x, (int, float)) else str(x))


def _at_least(issue: str, what: str, value, bound: float) -> Check:
    return Check(issue, f"{what} >= {bound:g}", _fmt(value), None if value is None else value >= bound)


def oneshot(m: dict, method: str, mod: str, K: int, level: str):
    return _get(m, "oneshot", method, mod, f"K{K}", level)


def uonis_checks(m: dict) -> list[Check]:
    out = []
    for mod in MODALITIES:
        for lv in LEVELS:
            out.append(_at_least("U-OnIS", f"U-OnIS {mod} K=1 {lv}", oneshot(m, "U-OnIS", mod, 1, lv), 80))
        out.append(_at_least("U-OnIS", f"U-OnIS {mod} K=4 stationary", oneshot(m, "U-OnIS", mod, 4, "stationary"), 50))
        out.append(_at_least("U-OnIS", f"U-OnIS {mod} validation sequence match",
                             _get(m, "skills", "U-OnIS", mod, "val", "sequence_match"), 80))
    out += ordering_checks(m, "U-OnIS", "S-OnIS >= U-OnIS > best baseline")
    return out


def _rows(m: dict):
    for mod in MODALITIES:
        for K in (1, 2, 4):
            for lv in LEVELS:
                yield mod, K, lv


def ordering_checks(m: dict, issue: str, what: str) -> list[Check]:
    """Every (modality, K, level) row: S-OnIS >= U-OnIS > the best baseline (``what`` names the
    rule; the baselines issue checks only S-OnIS > the best baseline)."""
    bad, n = [], 0
    for mod, K, lv in _rows(m):
        s, u = oneshot(m, "S-OnIS", mod, K, lv), oneshot(m, "U-OnIS", mod, K, lv)
        base = [v for b in BASELINES if (v := oneshot(m, b, mod, K, lv)) is not None]
        if s is None or not base:
            continue
        n += 1
        best = max(base)
        ok = (s >= u > best) if what.startswith("S-OnIS >= U-OnIS") and u is not None else s > best
        if not ok:
            bad.append(f"{mod} K={K} {lv}")
    return [Check(issue, f"{what} in every row", f"{n - len(bad)}/{n} rows" + (f"; not in {', '.join(bad)}" if bad else ""),
                  None if n == 0 else not bad)]


def baseline_checks(m: dict) -> list[Check]:
    out = [_at_least("baselines", f"{b} {mod} K=1 stationary", oneshot(m, b, mod, 1, "stationary"), t)
           for (b, mod), t in BASELINE_K1.items()]
    bad, n = [], 0
    for b in BASELINES:
        for mod in MODALITIES:
            for lv in LEVELS:
                k1, k4 = oneshot(m, b, mod, 1, lv), oneshot(m, b, mod, 4, lv)
                if k1 is None or k4 is None:
                    continue
                n += 1
                if k1 < k4:
                    bad.append(f"{b} {mod} {lv} ({k1:.1f} < {k4:.1f})")
    out.append(Check("baselines", "K=1 >= K=4 for every baseline", f"{n - len(bad)}/{n}" + (f"; not: {'; '.join(bad)}" if bad else ""),
                     None if n == 0 else not bad))
    out += ordering_checks(m, "baselines", "S-OnIS > best baseline")
    return out


def long_horizon_checks(m: dict) -> list[Check]:
    cells = _get(m, "ablations", "long_horizon", "cells") or {}

    def pct(mod, K):
        return _get(cells, f"{mod} | K = {K}", "percent")

    out = [_at_least("long horizons", "ceiling K=1", pct("true_skills", 1), 95),
           _at_least("long horizons", "ceiling K=4", pct("true_skills", 4), 80)]
    for mod in MODALITIES:
        out.append(_at_least("long horizons", f"OnIS {mod} K=1", pct(mod, 1), 90))
        out.append(_at_least("long horizons", f"OnIS {mod} K=4", pct(mod, 4), 60))
    out.append(_at_least("long horizons", "OnIS language K=10", pct("language", 10), 20))
    v10 = pct("video", 10)
    out.append(Check("long horizons", "OnIS video K=10 reported", _fmt(v10), v10 is not None))
    return out


def _zero_wide(d, path=()):
    """The paths of every [low, high] interval with low == high under ``d``."""
    if isinstance(d, dict):
        for k, v in d.items():
            yield from _zero_wide(v, (*path, k))
    elif isinstance(d, list) and len(d) == 2 and all(isinstance(x, (int, float)) for x in d):
        if d[0] == d[1]:
            yield "/".join(map(str, path))


def statistics_checks(m: dict) -> list[Check]:
    out = [Check("statistics", "interval_method named", _fmt(m.get("interval_method")), bool(m.get("interval_method")))]
    zero = list(_zero_wide(m.get("intervals", {}))) + list(_zero_wide(m.get("ablations", {})))
    out.append(Check("statistics", "no zero-wide interval", f"{len(zero)} zero-wide" + (f" (e.g. {zero[0]})" if zero else ""),
                     not zero))
    seeds = m.get("seeds") or {}
    few = {k: seeds.get(k) for k in MAIN_METHODS if (seeds.get(k) or 0) < 3}
    out.append(Check("statistics", "seeds >= 3 for every main method", json.dumps(seeds, sort_keys=True), not few))
    eps = _get(m, "episodes", "oneshot") or {}
    low = [f"{meth} {mod}: {n}" for meth, mods in eps.items() for mod, n in mods.items() if n < 576]
    out.append(Check("statistics", ">= 576 episodes per method and modality",
                     "all" if not low else "; ".join(low), None if not eps else not low))
    vq = _get(m, "oneshot", "S-OnIS w/ VQ")
    out.append(Check("statistics", "S-OnIS w/ VQ column in Tables 1/2", "present" if vq else "absent", bool(vq)))
    prov = m.get("provenance")
    if prov is None:
        out.append(Check("statistics", "every artifact made by the current code", "no provenance block", None))
    else:
        stale = sum(len(prov.get(k, [])) for k in ("stale_code", "stale_params", "missing"))
        out.append(Check("statistics", "every artifact made by the current code",
                         f"{prov.get('current')}/{prov.get('jobs')} current, commits {prov.get('commits')}", stale == 0))
    return out


# ---------------------------------------------------------------- budgets from the job records
def _records(repo: Path) -> list[dict]:
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from time_budget import records

    return records(repo)


def stage_budget(records: list[dict], rules: list[str], pipe) -> tuple[float, float, float] | None:
    """(job-minutes, critical path in minutes, the -j2 estimate) of these rules' jobs in the run's
    job ``records`` (:func:`_records`)."""
    recs = [r for r in records if r["rule"] in rules]
    if not recs:
        return None
    dur: dict[str, list[float]] = {}
    for r in recs:
        dur.setdefault(r["rule"], []).append((r["endtime"] - r["starttime"]) / 60)
    stages = {s.name: s for s in pipe.stages if s.name in dur}
    outs = {n: [o.replace("{cfg}", "*") for o in pipe.outputs(st)] for n, st in stages.items()}
    deps = {n: [a for a in stages if a != n and any(fnmatch.fnmatch(i, o) for i in pipe.inputs(st) for o in outs[a])]
            for n, st in stages.items()}
    memo: dict[str, float] = {}

    def path(n: str) -> float:
        if n not in memo:
            memo[n] = max(dur[n]) + max((path(d) for d in deps[n]), default=0.0)
        return memo[n]

    total = sum(sum(v) for v in dur.values())
    crit = max(path(n) for n in stages)
    return total, crit, max(total / 2, crit)


def budget_checks(repo: Path, profile: str | None) -> list[Check]:
    sys.path.insert(0, str(repo))
    from onis.pipeline import Pipeline

    pipe = Pipeline.from_params(str(repo / "params.yaml"), profile=profile)
    jobs = [s for s in pipe.stages if not s.is_aggregate]
    main = [s for s in jobs if s.variant is None]
    # U-OnIS's own stages and its Tables 1/2 evaluations (not the ceiling, unseen or robustness ones)
    uonis = [s.name for s in main if s.name.endswith("u_onis") and not s.name.startswith("evaluate_")]
    uonis += ["evaluate_u_onis_video", "evaluate_u_onis_language"]
    base = [s.name for s in main if s.group == "baselines" and not s.name.startswith("evaluate_unseen_")]
    chain = [s.name for s in jobs if s.variant == "long_horizon"]
    recs = _records(repo)
    out = []
    for issue, what, rules, bound, key in (("U-OnIS", "U-OnIS stages, -j2 estimate", uonis, 45, 2),
                                           ("baselines", "baselines' training + evaluation, job-minutes", base, 120, 0),
                                           ("long horizons", "the chain from scratch, -j2 estimate", chain, 60, 2)):
        b = stage_budget(recs, rules, pipe)
        if b is None:
            out.append(Check(issue, f"{what} <= {bound} min", "no job records", None))
        else:
            out.append(Check(issue, f"{what} <= {bound} min",
                             f"{b[key]:.1f} (job-min {b[0]:.1f}, critical path {b[1]:.1f}, {len(rules)} rules)", b[key] <= bound))
    if recs:   # the run's wall time from its job records, as tools/time_budget.py sums its parts
        from time_budget import split_parts, wall

        w = wall(recs, split_parts(recs, 600.0)) / 60
        out.append(Check("statistics", "the run's wall time <= 300 min", f"{w:.1f} ({len(recs)} jobs)", w <= 300))
    return out


def headline(m: dict, spread: dict | None = None) -> str:
    """The headline cells (every method of Tables 1/2, K = 1 / 4, stationary / high) as a markdown
    table: the mean over the seeds, its interval, the paper, and the between-seed range from the
    report's ``results/seeds/spread.json`` (``spread``)."""
    rng = {}
    for c in (spread or {}).get("cells", []):
        if c.get("specs", "oneshot") == "oneshot":
            rng[(c["method"], c["modality"], c["K"], c["level"])] = (100 * c["min"], 100 * c["max"])
    out = ["| method | modality | K | level | ours (mean over seeds) [interval] | seeds | seed range | paper |",
           "|---|---|---|---|---|---:|---|---:|"]
    for method, mods in m.get("oneshot", {}).items():
        for mod in MODALITIES:
            for K in (1, 4):
                for lv in ("stationary", "high"):
                    v = _get(mods, mod, f"K{K}", lv)
                    if v is None:
                        continue
                    iv = _get(m, "intervals", "oneshot", method, mod, f"K{K}", lv) or [None, None]
                    r = rng.get((method, mod, K, lv))
                    out.append(f"| {method} | {mod} | {K} | {lv} | {v:.1f} [{_fmt(iv[0])}, {_fmt(iv[1])}] | "
                               f"{_get(m, 'seeds', method) or '-'} | {f'{r[0]:.1f}-{r[1]:.1f}' if r else '-'} | "
                               f"{_fmt(_get(m, 'paper', 'oneshot', method, mod, f'K{K}', lv))} |")
    return "\n".join(out) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--metrics", default="results/metrics.json")
    ap.add_argument("--repo", default=None, help="a run's repository: also check the stage budgets")
    ap.add_argument("--profile", default="quick")
    ap.add_argument("--json", default=None, help="also write the checks here")
    ap.add_argument("--headline", default=None, metavar="SPREAD_JSON",
                    help="also print the headline cells, with the seed range from this results/seeds/spread.json")
    a = ap.parse_args(argv)
    m = json.loads(Path(a.metrics).read_text())
    checks = uonis_checks(m) + baseline_checks(m) + long_horizon_checks(m) + statistics_checks(m)
    if a.repo:
        checks += budget_checks(Path(a.repo).resolve(), a.profile)
    width = max(len(c.target) for c in checks)
    for c in checks:
        print(f"{c.issue:14s} {c.target:{width}s}  {c.verdict:6s}  {c.value}")
    missed = [c for c in checks if c.ok is False]
    print(f"{len(checks) - len(missed)} of {len(checks)} targets not missed ({sum(c.ok is None for c in checks)} n/a)")
    if a.headline:
        print()
        print(headline(m, json.loads(Path(a.headline).read_text()) if Path(a.headline).exists() else None))
    if a.json:
        Path(a.json).write_text(json.dumps([asdict(c) | {"verdict": c.verdict} for c in checks], indent=1) + "\n")
    return 1 if missed else 0


if __name__ == "__main__":
    sys.exit(main())
