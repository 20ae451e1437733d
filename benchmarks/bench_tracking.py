"""What MLflow tracking costs a stage: N stage-like processes that load the params and record
one run (the flattened params, a few metrics, a 200-point curve, one artifact), with tracking
off, ``ONIS_MLFLOW_FLUSH=sync`` (the run logged before the process exits) and ``defer``
(spooled; then one ``onis track-flush`` for all).
Prints seconds per stage process and the extra cost against tracking off, measured in the
same call on a fresh store in a temp directory.

    python benchmarks/bench_tracking.py --stages 6
"""
from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
STAGE = r"""
import sys
from onis import tracking
from onis.config import load_config
cfg = load_config(sys.argv[1], profile="tiny")
open("stage.log", "w").write("log")
with tracking.run("bench_stage", cfg) as rec:
    rec.log_metrics({"a": 1.0, "b": 2.0})
    rec.log_curve("loss", list(range(200)), [1.0 / (i + 1) for i in range(200)])
    rec.log_artifact("stage.log")
"""


def timed(cmd, env, cwd) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, env=env, cwd=cwd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - t0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--stages", type=int, default=6)
    ap.add_argument("--out", default=None, help="also write the result here (JSON)")
    a = ap.parse_args(argv)
    tmp = Path(tempfile.mkdtemp(prefix="onis-bench-tracking-"))
    try:
        shutil.copy(ROOT / "params.yaml", tmp / "params.yaml")
        (tmp / "stage.py").write_text(STAGE)
        base = {**os.environ, "PYTHONPATH": str(ROOT), "MLFLOW_DISABLE_TELEMETRY": "true"}
        base.pop("MLFLOW_TRACKING_URI", None)
        cmd = [sys.executable, "stage.py", str(tmp / "params.yaml")]
        res = {}
        for mode in ("off", "sync", "defer"):
            env = {**base, "ONIS_MLFLOW": "0" if mode == "off" else "1", "ONIS_MLFLOW_FLUSH": mode}
            if mode == "sync":   # the store exists already (its creation is paid once per repository)
                timed(cmd, env, tmp)
            res[mode] = sum(timed(cmd, env, tmp) for _ in range(a.stages)) / a.stages
        flush = timed([sys.executable, "-m", "onis.cli", "track-flush"], {**base, "ONIS_MLFLOW": "1"}, tmp)
        off = res["off"]
        print(f"stage process, tracking off: {off:.2f} s")
        print(f"sync  (log before exit):     {res['sync']:.2f} s  -> +{res['sync'] - off:.2f} s per stage")
        print(f"defer (spool):               {res['defer']:.2f} s  -> +{res['defer'] - off:.2f} s per stage")
        print(f"one `onis track-flush` of the {a.stages} spooled runs: {flush:.2f} s, off the stages "
              "(MLflow's import and store opened once for all)")
        sys.path.insert(0, str(Path(__file__).resolve().parent))
        from _common import write_result

        write_result(a.out, "bench_tracking", {"stages": a.stages, "seconds_per_stage": res,
                                               "flush_seconds": flush}, argv)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
