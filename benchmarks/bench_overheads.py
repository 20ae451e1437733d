"""The pipeline's fixed overheads: building the stage graph
(``Pipeline.from_params``: params.yaml read once, every variant's overrides resolved),
Snakemake's parse + DAG (``snakemake -n all``), and a ``dvc status``, each the median of
``--repeat`` runs in a directory of your choice (a finished pipeline measures the no-op case;
a fresh clone the cost on a tree with nothing built).  Targets: <= 3 s to parse the DAG,
<= 5 s for a no-op ``dvc status`` / ``snakemake -n all``.

    python benchmarks/bench_overheads.py --repo . --profile quick --repeat 3
"""
from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent


def _timed(cmd, cwd, env) -> float:
    t = time.perf_counter()
    subprocess.run(cmd, cwd=cwd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=False)
    return time.perf_counter() - t


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repo", default=str(ROOT), help="the pipeline directory (default: this checkout)")
    ap.add_argument("--profile", default="quick")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--no-dvc", action="store_true", help="skip dvc status (no .dvc/ there)")
    ap.add_argument("--out", default=None, help="also write the result here (JSON)")
    a = ap.parse_args(argv)
    env = dict(os.environ, PATH=f"{BIN}{os.pathsep}{os.environ.get('PATH', '')}", ONIS_MLFLOW="0")
    graph = [sys.executable, "-c", "import sys; from onis.pipeline import Pipeline; "
             f"Pipeline.from_params('params.yaml', profile='{a.profile}')"]
    rows = [("Pipeline.from_params (stage graph)", graph, 3.0),
            ("snakemake -n all (parse + DAG)", [str(BIN / "snakemake"), "-n", "all", "--config",
                                                 f"profile={a.profile}"], 5.0)]
    if not a.no_dvc and (Path(a.repo) / ".dvc").exists():
        rows.append(("dvc status", [str(BIN / "dvc"), "status"], 5.0))
    print(f"{a.repo} (profile {a.profile}, median of {a.repeat})")
    res = {"profile": a.profile, "repeat": a.repeat, "seconds": {}, "targets": {}}
    for name, cmd, target in rows:
        t = statistics.median(_timed(cmd, a.repo, env) for _ in range(a.repeat))
        res["seconds"][name], res["targets"][name] = round(t, 3), target
        print(f"  {name:40s} {t:6.2f} s   (target <= {target:.0f} s)")
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from _common import write_result

    write_result(a.out, "bench_overheads", res, argv)
    return 0


if __name__ == "__main__":
    sys.exit(main())
