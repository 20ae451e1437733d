"""What every experiment shares: its command line (profile, params, threads, ``--set``
overrides, ``--out``), the resolved params, and its result file.

A result file is ``results/experiments/<name>.json`` (``--out`` elsewhere), written atomically:
``{"experiment", "argv", "profile", "variant", "overrides", "git_commit", "date", "seconds", "result"}``,
``git_commit`` from :func:`onis.utils.gitinfo.git_commit` (``-dirty`` when the tracked sources
differed from it), ``argv`` the command as run from the repository root.  docs/experiments.md
cites these files; params.yaml's comments cite the ones that chose a value.
"""
from __future__ import annotations

import argparse
import datetime as dt
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "results" / "experiments"


def parser(doc: str, name: str, profile: str = "quick") -> argparse.ArgumentParser:
    """An ``ArgumentParser`` with the shared options; ``name`` is the experiment's result name."""
    ap = argparse.ArgumentParser(prog=f"experiments/{name}.py", description=doc,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.set_defaults(experiment=name)
    ap.add_argument("--profile", default=profile, help=f"params profile (default {profile})")
    ap.add_argument("--params", default=str(ROOT / "params.yaml"))
    ap.add_argument("--threads", type=int, default=1, help="torch / BLAS threads (default 1)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="params override (YAML value), repeatable, e.g. dynamics_encoder.vq=false")
    ap.add_argument("--variant", default=None, help="apply a pipeline variant's overrides (onis/variants.py, "
                    "with its sizes for the profile), e.g. long_horizon")
    ap.add_argument("--out", default=None, help=f"result JSON (default results/experiments/{name}.json)")
    return ap


def parse(ap: argparse.ArgumentParser, argv=None) -> argparse.Namespace:
    """Parse, set the thread count before numpy / torch start their pools (torch reads
    ``OMP_NUM_THREADS`` when it is imported), start the clock."""
    from onis.cli.base import set_threads   # the thread variables of every onis command

    a = ap.parse_args(argv)
    a.argv = list(sys.argv[1:] if argv is None else argv)
    set_threads(a.threads)
    os.environ.setdefault("ONIS_NO_PROGRESS", "1")
    a.t0 = time.time()
    return a


def set_overrides(a) -> dict:
    """The ``--set KEY=VALUE`` overrides, values parsed as YAML (as ``onis --set``)."""
    from onis.config import ConfigError, parse_overrides

    try:
        return parse_overrides(a.set)
    except ConfigError as e:
        raise SystemExit(str(e))


def variant_overrides(name: str | None, profile: str) -> dict:
    """The overrides of the pipeline variant ``name`` on ``profile`` ({} for none)."""
    if not name:
        return {}
    from onis.variants import VARIANTS

    v = next((v for v in VARIANTS if v.name == name), None)
    if v is None:
        raise SystemExit(f"--variant {name!r}: not one of {sorted(x.name for x in VARIANTS)}")
    return dict(v.for_profile(profile).overrides)


def load_cfg(a, overrides: dict | None = None):
    """The params of ``--profile`` with, in this order, ``--variant``'s overrides, ``overrides``
    and ``--set`` applied."""
    from onis.config import load_config

    return load_config(a.params, a.profile, overrides={**variant_overrides(a.variant, a.profile),
                                                       **(overrides or {}), **set_overrides(a)})


def score_rows(modality: str, results, Ks) -> list[dict]:
    """One row per K of a modality's episode results: the mean score and the full completions
    (percent), printed as they come."""
    import numpy as np

    rows = []
    for K in Ks:
        s = [r.score for r in results if r.K == K]
        row = {"modality": modality, "K": K, "episodes": len(s), "score": round(100 * float(np.mean(s)), 1),
               "full_completion": round(100 * float(np.mean([x == 1 for x in s])), 1)}
        rows.append(row)
        print(row, flush=True)
    return rows


def write_result(a, result) -> Path:
    """Write the result file of ``a.experiment`` (``--out`` or the default); returns its path."""
    from onis.utils.gitinfo import git_commit
    from onis.utils.io import atomic_write_json

    out = Path(a.out) if a.out else RESULTS / f"{a.experiment}.json"
    record = {"experiment": a.experiment, "argv": [f"experiments/{a.experiment}.py", *a.argv],
              "profile": a.profile, "variant": a.variant, "overrides": set_overrides(a), "git_commit": git_commit(str(ROOT)),
              "date": dt.datetime.now(dt.timezone.utc).strftime("%Y-%m-%d"),
              "seconds": round(time.time() - a.t0, 1), "result": result}
    atomic_write_json(out, record)
    print(f"{a.experiment}: wrote {out}", flush=True)
    return out
