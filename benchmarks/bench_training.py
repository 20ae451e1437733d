"""How fast every trainer of the pipeline trains, against what its arithmetic allows.

For each trainer the benchmark runs its REAL pipeline stage command (the quick profile's, from
:class:`onis.pipeline.Pipeline`) in this process, in a finished run's directory (``--artifacts``:
its data, embeddings and labels are the stage's inputs), and watches the stage's own training
loop through its progress bar (the one :func:`onis.train.fit` and the domain CLIP's loop
advance once per optimiser step; replaced here by a recorder, so no profiler runs inside a
timed step):

* ``steps_per_s``: optimiser steps per second of the real loop (data assembly, forward,
  backward, optimiser, EMA, loss bookkeeping), over ``--steps`` steps after ``--warmup``;
* ``roofline_ratio``: the time the step's dense matmuls take when timed alone, divided by the
  real step's time.  The matmuls are those of one recorded step (a ``TorchDispatchMode`` on
  the step after the timed ones): every ``mm`` / ``addmm`` / ``bmm`` / ``baddbmm`` at its
  shapes, the LSTM/GRU layers as their gate GEMMs (input projection over all steps, the
  recurrent projection step by step; backward: the input and weight gradients), attention as
  its four (backward) / two (forward) batched GEMMs, convolutions as their im2col GEMMs --
  each replayed on fresh tensors of the same shapes in this process;
* ``stage_split`` / ``stage_s``: where the stage's wall time went in a pipeline run (the
  ``stage time`` line of its log, :mod:`onis.utils.timing`; ``--logs``: that run's
  ``results/logs``), and ``stage_s_before`` from the logs of a run of earlier code
  (``--before-logs``: the first to the last line of each stage's log);
* ``steps_per_s_before``: the same measurement with another checkout's ``onis`` (``--before-code
  DIR``; run in a subprocess with ``PYTHONPATH=DIR``);
* ``steps_per_s_2_threads`` (``--scaling TRAINER...``): the loop with 2 threads instead of the
  stage's own count (what a second core per job would give).

    python benchmarks/bench_training.py --artifacts /path/to/quick/run --logs /path/to/quick/run/results/logs \\
        [--before-code DIR --before-logs DIR] [--trainers skill_transfer dt] --out results/benchmarks/training.json

The stages stop after the recorded step (nothing is written into ``--artifacts``).
``--stage-logs-into FILE --logs DIR`` measures nothing: it takes FILE's step measurements and
refreshes every trainer's stage split from a later timed run's logs (``result.stage_logs``).
"""
from __future__ import annotations

import argparse
import collections
import datetime as dt
import json
import os
import platform
import re
import shlex
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent

# trainer -> (its quick pipeline stage, the params key of its batch size)
TRAINERS = {
    "domain_clip": ("train_domain_clip", "clip.domain.batch_size"),
    "s_onis": ("train_s_onis", "skills.s_onis.batch_size"),
    "u_onis": ("train_u_onis", "skills.u_onis.batch_size"),
    "skill_decoder": ("train_skill_decoder_s_onis", "skills.decoder.batch_size"),
    "skill_transfer": ("train_transfer_s_onis", "skill_transfer.batch_size"),
    "bcz": ("train_bcz", "baselines.bcz.batch_size"),
    "dt": ("train_dt_language", "baselines.dt.batch_size"),
    "mgdt": ("train_mgdt_language", "baselines.dt.batch_size"),
    "spirl": ("train_spirl_language", "baselines.spirl.batch_size"),
}
# the modules whose name ``progress_bar`` is a training loop's bar
LOOP_MODULES = ("onis.train.loop", "onis.clip.domain")


class _Done(BaseException):
    """Stops the stage after the recorded step (a BaseException: the CLI's handler lets it through)."""


# --------------------------------------------------------------------------- dense ops of one step
def _gemm(m, k, n, batch=1):
    return ("bmm", (batch, m, k, n)) if batch > 1 else ("mm", (m, k, n))


def dense_gemms(func, args) -> list[tuple[str, tuple]]:
    """The GEMMs of one dense aten call (empty: not a dense op)."""
    name = str(func.overloadpacket).split(".")[-1]
    sh = [tuple(a.shape) if hasattr(a, "shape") else None for a in args]
    if name == "mm":
        (m, k), (_, n) = sh[0], sh[1]
        return [_gemm(m, k, n)]
    if name == "addmm":
        (m, k), (_, n) = sh[1], sh[2]
        return [_gemm(m, k, n)]
    if name in ("bmm", "baddbmm"):
        a, b = (sh[0], sh[1]) if name == "bmm" else (sh[1], sh[2])
        return [_gemm(a[1], a[2], b[2], a[0])]
    if name in ("mkldnn_rnn_layer", "mkldnn_rnn_layer_backward"):
        x, w_ih, hx = args[0], args[1], args[5]
        B, H = hx.shape[-2], hx.shape[-1]
        G, I = w_ih.shape
        T = x.numel() // (B * I)
        if name == "mkldnn_rnn_layer":       # x W_ih^T over all steps; h W_hh^T step by step
            return [_gemm(B * T, I, G)] + [_gemm(B, H, G)] * T
        return ([_gemm(B * T, G, I), _gemm(G, B * T, I), _gemm(G, B * T, H)]   # dX, dW_ih, dW_hh
                + [_gemm(B, G, H)] * T)                                        # dh, step by step
    if name.startswith("_scaled_dot_product") and "attention" in name:
        q, k = sh[0], sh[1]
        bh, L, S, d = q[0] * q[1], q[2], k[2], q[3]
        fwd = [_gemm(L, d, S, bh), _gemm(L, S, d, bh)]
        return fwd if not name.endswith("backward") else fwd + [_gemm(S, L, d, bh), _gemm(L, d, S, bh)]
    if name in ("convolution", "convolution_backward"):
        xs, ws = (sh[0], sh[1]) if name == "convolution" else (sh[1], sh[2])
        stride = args[3] if name == "convolution" else args[4]
        out_h = (xs[2] - ws[2]) // stride[0] + 1
        out_w = (xs[3] - ws[3]) // stride[1] + 1
        M, K, N = xs[0] * out_h * out_w, ws[1] * ws[2] * ws[3], ws[0]
        if name == "convolution":
            return [_gemm(M, K, N)]
        mask = args[-1]
        return ([_gemm(M, N, K)] if mask[0] else []) + ([_gemm(N, M, K)] if mask[1] else [])
    return []


def record_dense():
    """A dispatch mode that collects the GEMMs of every dense op run under it (``.gemms``)."""
    from torch.utils._python_dispatch import TorchDispatchMode

    class Recorder(TorchDispatchMode):
        def __init__(self):
            super().__init__()
            self.gemms: collections.Counter = collections.Counter()

        def __torch_dispatch__(self, func, types, args=(), kwargs=None):
            for g in dense_gemms(func, args):
                self.gemms[g] += 1
            return func(*args, **(kwargs or {}))

    return Recorder()


def time_gemms(gemms: collections.Counter, min_s: float = 0.02) -> tuple[float, float]:
    """(seconds, GFLOP) of the GEMMs run alone on fresh float32 tensors, ``count`` times each."""
    import torch

    total, flop = 0.0, 0.0
    for (kind, shape), count in gemms.items():
        if kind == "mm":
            m, k, n = shape
            a, b = torch.randn(m, k), torch.randn(k, n)
            fn = lambda: torch.mm(a, b)  # noqa: E731
            f = 2.0 * m * k * n
        else:
            bt, m, k, n = shape
            a, b = torch.randn(bt, m, k), torch.randn(bt, k, n)
            fn = lambda: torch.bmm(a, b)  # noqa: E731
            f = 2.0 * bt * m * k * n
        fn()
        reps, t = 1, 0.0
        while True:
            t0 = time.perf_counter()
            for _ in range(reps):
                fn()
            t = time.perf_counter() - t0
            if t >= min_s:
                break
            reps *= 2
        total += count * t / reps
        flop += count * f
    return total, flop / 1e9


# --------------------------------------------------------------------------- the stage's loop, watched
class _Bar:
    """Stands in for a training loop's progress bar: a tick per optimiser step."""

    def __init__(self, watch, iterable=None):
        self.watch, self.iterable = watch, iterable

    def __iter__(self):
        for x in self.iterable:
            self.watch.tick()
            yield x

    def update(self, n=1):
        self.watch.tick()

    def set_postfix(self, *a, **k):
        pass

    def close(self):
        pass


class Watch:
    def __init__(self, warmup: int, steps: int):
        self.warmup, self.steps = warmup, steps
        self.ticks: list[float] = []
        self.recorder = None
        self.gemms = None

    def bar(self, iterable=None, **_):
        return _Bar(self, iterable)

    def tick(self):
        self.ticks.append(time.perf_counter())
        n = len(self.ticks)
        if n == self.warmup + self.steps + 1:        # the timed steps are done: record the next one
            self.recorder = record_dense()
            self.recorder.__enter__()
        elif n == self.warmup + self.steps + 2:
            self.recorder.__exit__(None, None, None)
            self.gemms = self.recorder.gemms
            raise _Done

    def steps_per_s(self) -> float:
        a, b = self.ticks[self.warmup], self.ticks[self.warmup + self.steps]
        return self.steps / (b - a)


def stage_argv(stage_name: str, profile: str, tmp: str, threads: int | None = None) -> list[str]:
    """The stage's command (this checkout's params.yaml), its log and outputs in ``tmp``
    (``threads``: instead of the stage's own thread count)."""
    import onis
    from onis.pipeline import Pipeline

    root = Path(onis.__file__).resolve().parents[1]
    pipe = Pipeline.from_params(str(root / "params.yaml"), profile=profile)
    argv = shlex.split(pipe.command(pipe.stage(stage_name)))[1:]
    out, skip = [], None
    for i, a in enumerate(argv):
        if skip:
            out.append(skip)
            skip = None
            continue
        out.append(a)
        if a in ("--log", "--out", "--metrics"):
            skip = os.path.join(tmp, f"{a[2:]}_{os.path.basename(argv[i + 1])}")
        elif a == "--threads" and threads:
            skip = str(threads)
    return out


def measure(trainer: str, profile: str, warmup: int, steps: int, threads: int | None = None) -> dict:
    """Steps/s and the roofline of one trainer's real loop (cwd: a finished run's directory)."""
    import importlib

    import onis.cli
    import torch

    stage_name, batch_key = TRAINERS[trainer]
    watch = Watch(warmup, steps)
    saved = {}
    for m in LOOP_MODULES:
        mod = importlib.import_module(m)
        saved[m] = mod.progress_bar
        mod.progress_bar = watch.bar
    with tempfile.TemporaryDirectory() as tmp:
        argv = stage_argv(stage_name, profile, tmp, threads)
        t0 = time.perf_counter()
        try:
            rc = onis.cli.main(argv)
            raise SystemExit(f"{stage_name}: finished (rc {rc}) before {warmup + steps + 2} steps; "
                             "use fewer --steps")
        except _Done:
            pass
        finally:
            for m, bar in saved.items():
                importlib.import_module(m).progress_bar = bar
    step_s = 1.0 / watch.steps_per_s()
    gemm_s, gflop = time_gemms(watch.gemms)
    from onis.config import load_config

    root = Path(onis.cli.__file__).resolve().parents[2]
    batch = load_config(str(root / "params.yaml"), profile=profile).get(batch_key)
    return {"stage": stage_name, "batch": batch, "steps_per_s": 1.0 / step_s, "step_ms": 1e3 * step_s,
            "matmul_ms": 1e3 * gemm_s, "matmul_gflop": gflop, "roofline_ratio": gemm_s / step_s,
            "threads": torch.get_num_threads(), "seconds_to_first_step": watch.ticks[0] - t0}


# --------------------------------------------------------------------------- stage logs
_TS = re.compile(r"^(\d{4}-\d\d-\d\d \d\d:\d\d:\d\d)")


def log_span(path: Path) -> float | None:
    """Seconds from the first to the last timestamped line of a stage log."""
    if not path.exists():
        return None
    stamps = [m.group(1) for line in path.read_text(errors="replace").splitlines() if (m := _TS.match(line))]
    if len(stamps) < 2:
        return None
    f = "%Y-%m-%d %H:%M:%S"
    return (dt.datetime.strptime(stamps[-1], f) - dt.datetime.strptime(stamps[0], f)).total_seconds()


def stage_split(logs: Path | None, stage_name: str) -> tuple[dict | None, float | None]:
    from onis.utils.timing import parse_log

    if logs is None:
        return None, None
    p = logs / f"{stage_name}.log"
    split = parse_log(p.read_text(errors="replace")) if p.exists() else None
    return split, (split or {}).get("total", log_span(p))


def refresh_stage_logs(a, argv) -> int:
    """``--stage-logs-into``: the step measurements of an earlier result, the stage split and
    ``stage_s`` of each trainer's stage from the logs of a later timed run (``stage_logs`` says which)."""
    if not a.logs:
        raise SystemExit("--stage-logs-into needs --logs")
    with open(a.stage_logs_into) as f:
        rec = json.load(f)
    result = rec["result"]
    logs, blogs = Path(a.logs), Path(a.before_logs) if a.before_logs else None
    for t, r in result["trainers"].items():
        r["stage_split"], r["stage_s"] = stage_split(logs, r["stage"])
        if blogs is not None:
            r["stage_s_before"] = stage_split(blogs, r["stage"])[1]
        print(f"{t:15s} stage {r['stage_s']} s (before {r['stage_s_before']} s)")
    result["stage_logs"] = {"logs": str(logs.resolve()), "steps_measured_at": {k: rec.get(k) for k in ("git_commit", "date", "argv")}}
    sys.path.insert(0, str(HERE))
    from _common import write_result

    write_result(a.out or a.stage_logs_into, "bench_training", result, argv)
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--artifacts", default=None, help="a finished run's directory (the stages' inputs)")
    ap.add_argument("--profile", default="quick")
    ap.add_argument("--trainers", nargs="+", default=list(TRAINERS), choices=list(TRAINERS))
    ap.add_argument("--warmup", type=int, default=5)
    ap.add_argument("--steps", type=int, default=30, help="timed steps per trainer")
    ap.add_argument("--logs", default=None, help="results/logs of the timed pipeline run (stage split)")
    ap.add_argument("--before-code", default=None, help="a checkout of the earlier code (steps_per_s_before)")
    ap.add_argument("--before-logs", default=None, help="results/logs of a run of the earlier code (stage_s_before)")
    ap.add_argument("--scaling", nargs="*", default=[], choices=list(TRAINERS),
                    help="these trainers also with 2 threads (steps_per_s_2_threads)")
    ap.add_argument("--json-only", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--stage-logs-into", default=None, metavar="JSON",
                    help="measure nothing: refresh the stage split / stage_s of this earlier result from --logs "
                         "(a later timed run's logs), written to --out (default: the same file)")
    ap.add_argument("--out", default=None)
    a = ap.parse_args(argv)
    if a.stage_logs_into:
        return refresh_stage_logs(a, argv)
    if not a.artifacts:
        ap.error("--artifacts is required (unless --stage-logs-into)")
    os.environ.setdefault("ONIS_MLFLOW", "0")
    os.environ.setdefault("HF_HUB_OFFLINE", "1")
    art = Path(a.artifacts).resolve()
    here = os.getcwd()
    os.chdir(art)
    try:
        rows = {}
        for t in a.trainers:
            rows[t] = measure(t, a.profile, a.warmup, a.steps)
            if t in a.scaling:
                rows[t]["steps_per_s_2_threads"] = measure(t, a.profile, a.warmup, a.steps, threads=2)["steps_per_s"]
            if not a.json_only:
                r = rows[t]
                print(f"{t:15s} batch {r['batch']!s:>5} {r['steps_per_s']:8.2f} steps/s  step {r['step_ms']:8.2f} ms  "
                      f"matmuls {r['matmul_ms']:7.2f} ms  roofline {r['roofline_ratio']:.2f}", flush=True)
    finally:
        os.chdir(here)
    if a.json_only:
        print("BENCH_JSON " + json.dumps(rows))
        return 0
    before = {}
    if a.before_code:
        env = dict(os.environ, PYTHONPATH=os.path.abspath(a.before_code))
        cmd = [sys.executable, __file__, "--json-only", "--artifacts", str(art), "--profile", a.profile,
               "--warmup", str(a.warmup), "--steps", str(a.steps), "--trainers", *a.trainers]
        res = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True)
        before = json.loads(res.stdout.split("BENCH_JSON ", 1)[1])
    logs = Path(a.logs) if a.logs else None
    blogs = Path(a.before_logs) if a.before_logs else None
    import torch

    trainers = {}
    for t, r in rows.items():
        split, stage_s = stage_split(logs, r["stage"])
        _, stage_before = stage_split(blogs, r["stage"])
        trainers[t] = {**r, "steps_per_s_before": (before.get(t) or {}).get("steps_per_s"),
                       "stage_split": split, "stage_s": stage_s, "stage_s_before": stage_before}
        b = trainers[t]
        print(f"{t:15s} before {b['steps_per_s_before'] or float('nan'):8.2f} steps/s; stage {stage_s} s "
              f"(before {stage_before} s)")
    sys.path.insert(0, str(HERE))
    from _common import write_result

    result = {"machine": f"{platform.machine()}, {os.cpu_count()} cores, {platform.processor() or platform.platform()}",
              "torch": torch.__version__, "threads": {t: r["threads"] for t, r in rows.items()},
              "profile": a.profile, "warmup": a.warmup, "steps": a.steps, "trainers": trainers}
    write_result(a.out, "bench_training", result, argv)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
