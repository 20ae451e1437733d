"""The measured time of a Snakemake run, per stage group (docs/benchmarks.md, "Time budget"): from the job
records Snakemake keeps in ``.snakemake/metadata`` (start and end of every job it ran; jobs
only touched by ``onis sync`` have none).  Per group of ``onis/pipeline.py`` (data, clip,
skills, dynamics, baselines, evaluate, ablations, report; a variant's copies count in the
group of their variant: ``seeds`` or ``ablations``): jobs, the sum of job durations (CPU-side
cost at 1 job per core) and the wall-clock span; then the whole run's wall time.

A run made in parts (Snakemake stopped and resumed later) has gaps with no job running; a gap
longer than ``--gap`` seconds ends a part, and the wall time is the sum of the parts' spans (the
same for a group: the span of its jobs within each part, summed).  ``--out``: the numbers as JSON,
``{"all_wall_min", "all_job_min", "jobs", "parts", "groups": {group: {"jobs", "job_min", "wall_min"}}}``.

    python tools/time_budget.py --repo . --profile quick [--since 2026-12-17T09:00] [--out FILE]
"""
from __future__ import annotations

import argparse
import datetime as dt
import json
import sys
from collections import defaultdict
from pathlib import Path


def records(repo: Path, since: float | None = None) -> list[dict]:
    out = []
    md = repo / ".snakemake" / "metadata"
    for f in sorted(md.iterdir()) if md.exists() else []:
        try:
            r = json.loads(f.read_text())
        except (OSError, ValueError):
            continue
        if r.get("incomplete") or not r.get("starttime") or not r.get("endtime"):
            continue
        if since is not None and r["starttime"] < since:
            continue
        out.append(r)
    # one record per output file: a job with several outputs has several identical records
    uniq = {(r["rule"], r["starttime"]): r for r in out}
    return list(uniq.values())


def split_parts(recs: list[dict], gap: float) -> list[tuple[float, float]]:
    """The run's parts: the busy intervals (jobs overlapping or closer than ``gap`` s)."""
    parts: list[list[float]] = []
    for r in sorted(recs, key=lambda r: r["starttime"]):
        if parts and r["starttime"] - parts[-1][1] <= gap:
            parts[-1][1] = max(parts[-1][1], r["endtime"])
        else:
            parts.append([r["starttime"], r["endtime"]])
    return [(a, b) for a, b in parts]


def wall(recs: list[dict], parts: list[tuple[float, float]]) -> float:
    """Wall time of some jobs: their span within each part, summed over the parts."""
    out = 0.0
    for a, b in parts:
        inside = [r for r in recs if a <= r["starttime"] <= b]
        if inside:
            out += max(r["endtime"] for r in inside) - min(r["starttime"] for r in inside)
    return out


def group_of(rule: str, stages: dict) -> str:
    st = stages.get(rule)
    if st is None:
        return "other"
    if st.variant is not None:
        from onis.variants import VARIANTS

        return next((v.group for v in VARIANTS if v.name == st.variant), st.group)
    return st.group


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repo", default=".")
    ap.add_argument("--profile", default=None)
    ap.add_argument("--since", default=None, help="only jobs started after this ISO time")
    ap.add_argument("--gap", type=float, default=600.0, help="seconds without a running job that end a part")
    ap.add_argument("--out", default=None, help="also write the numbers here (JSON)")
    a = ap.parse_args(argv)
    repo = Path(a.repo).resolve()
    sys.path.insert(0, str(repo))
    from onis.pipeline import Pipeline

    pipe = Pipeline.from_params(str(repo / "params.yaml"), profile=a.profile)
    stages = {s.name: s for s in pipe.stages}
    since = dt.datetime.fromisoformat(a.since).timestamp() if a.since else None
    recs = records(repo, since)
    if not recs:
        print(f"{repo}: no job records in .snakemake/metadata")
        return 1
    parts = split_parts(recs, a.gap)
    by = defaultdict(list)
    for r in recs:
        by[group_of(r["rule"], stages)].append(r)
    print(f"{repo} (profile {pipe.profile}): {len(recs)} jobs in {len(parts)} part(s)")
    print(f"{'group':12s} {'jobs':>5s} {'sum of jobs':>12s} {'wall span':>10s}")
    groups = {}
    for g in sorted(by, key=lambda g: min(r["starttime"] for r in by[g])):
        rs = by[g]
        total = sum(r["endtime"] - r["starttime"] for r in rs)
        span = wall(rs, parts)
        groups[g] = {"jobs": len(rs), "job_min": round(total / 60, 2), "wall_min": round(span / 60, 2)}
        print(f"{g:12s} {len(rs):5d} {total / 60:10.1f} m {span / 60:8.1f} m")
    total = sum(r["endtime"] - r["starttime"] for r in recs)
    span = wall(recs, parts)
    print(f"{'all':12s} {len(recs):5d} {total / 60:10.1f} m {span / 60:8.1f} m")
    if a.out:
        from onis.utils.io import atomic_write_json

        atomic_write_json(a.out, {"profile": pipe.profile, "jobs": len(recs), "parts": len(parts),
                                  "all_wall_min": round(span / 60, 2), "all_job_min": round(total / 60, 2),
                                  "groups": groups})
        print(f"time_budget: wrote {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
