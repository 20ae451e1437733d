"""Byte identity of two pipeline runs: the sha256 of every output of every
job (the DVC-tracked outputs, cached or git-tracked: ``onis.pipeline``) in run A and run B,
and the list of those that differ or are missing.

    python tools/compare_runs.py RUN_A RUN_B --profile tiny
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def main(argv=None) -> int:
    from onis.pipeline import Pipeline
    from onis.utils.io import file_sha256

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("a")
    ap.add_argument("b")
    ap.add_argument("--profile", default="tiny")
    a = ap.parse_args(argv)
    A, B = Path(a.a), Path(a.b)
    pipe = Pipeline.from_params(str(A / "params.yaml"), profile=a.profile, params_arg="params.yaml")
    outs = sorted({o for j in pipe.jobs() for o in j.outs})
    same, differ, missing = [], [], []
    for o in outs:
        fa, fb = A / o, B / o
        if not (fa.is_file() and fb.is_file()):
            missing.append(o)
        elif file_sha256(fa) == file_sha256(fb):
            same.append(o)
        else:
            differ.append(o)
    print(f"{len(outs)} outputs: {len(same)} identical, {len(differ)} differ, {len(missing)} missing")
    for o in differ:
        print(f"  differs: {o}")
    for o in missing:
        print(f"  missing: {o}")
    return 1 if differ or missing else 0


if __name__ == "__main__":
    sys.exit(main())
