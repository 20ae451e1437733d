"""MLflow tracking for pipeline stages.

Default store: ``sqlite:///<root>/mlflow.db`` (artifacts under ``<root>/mlruns/``), where
``<root>`` is the directory holding the params file (the repository root); the
environment variable ``MLFLOW_TRACKING_URI`` overrides it.  ``ONIS_MLFLOW=0`` disables
tracking (the stage still runs).  Browse runs with::

    mlflow ui --backend-store-uri sqlite:///mlflow.db

Usage in a stage::

    with tracking.run("generate_data", cfg, tags={"config_id": 3}) as rec:
        ...
        rec.log_metrics({"episodes": 240})
        rec.log_artifact("results/logs/generate_data/cfg3.log")

Each run records the flattened resolved params, the tags ``stage``, ``profile``,
``git_commit``, ``params_hash`` and the given tags.  Metrics and artifacts are collected in
memory; when the stage ends its run is written to the spool ``<root>/mlruns/.spool/`` (one
JSON record, written atomically, with frozen copies of the artifacts) and logged to MLflow
off the stage's critical path: importing MLflow and opening its store cost ~5-9 s per
process on 2 cores, paid once per flush instead of once per stage.  ``ONIS_MLFLOW_FLUSH``:

* ``detach`` (default; ``dvc repro``): the stage starts a background flusher and exits;
* ``defer`` (set by the Snakefile): nothing is started; Snakemake's ``onsuccess`` /
  ``onerror`` run ``onis track-flush`` once for the whole workflow;
* ``sync``: the stage logs its run before it exits.

A flush logs every spooled record under a file lock (``mlruns/.onis.lock``: concurrent sqlite
writers, or two processes creating the schema at once, would race) and removes it; a record
that fails stays for the next flush, so a killed workflow loses no run (``onis track-flush``
logs what is left).  Tracking never fails a stage: an MLflow error is logged as a warning.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import logging
import os
import shutil
import subprocess
import sys
import time
import uuid
from pathlib import Path
from typing import Any, Iterator, Mapping

log = logging.getLogger(__name__)

EXPERIMENT = "onis"
FLUSH_MODES = ("detach", "defer", "sync")
os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")


def enabled() -> bool:
    return os.environ.get("ONIS_MLFLOW", "1").strip().lower() not in ("0", "false", "no", "off")


def flush_mode() -> str:
    """``ONIS_MLFLOW_FLUSH`` (module docstring); an unknown value falls back to ``detach`` with a warning."""
    mode = os.environ.get("ONIS_MLFLOW_FLUSH", "detach").strip().lower()
    if mode not in FLUSH_MODES:
        log.warning("ONIS_MLFLOW_FLUSH=%r is not one of %s: using 'detach'", mode, list(FLUSH_MODES))
        return "detach"
    return mode


def spool_dir(root: str | os.PathLike) -> Path:
    return Path(root).resolve() / "mlruns" / ".spool"


def tracking_root(cfg=None) -> Path:
    if cfg is not None and getattr(cfg, "path", None):
        return Path(cfg.path).resolve().parent
    return Path.cwd()


def tracking_uri(root: str | os.PathLike | None = None) -> str:
    uri = os.environ.get("MLFLOW_TRACKING_URI")
    if uri:
        return uri
    root = Path(root or Path.cwd()).resolve()
    return f"sqlite:///{root / 'mlflow.db'}"


class Recorder:
    """Collects what a stage wants logged; flushed to MLflow at the end."""

    def __init__(self) -> None:
        self.metrics: dict[str, float] = {}
        self.params: dict[str, Any] = {}
        self.tags: dict[str, str] = {}
        self.artifacts: list[tuple[str, str | None]] = []
        self.history: dict[str, list[tuple[int, float]]] = {}  # per-step series (loss curves)

    def log_metric(self, key: str, value: float, step: int | None = None) -> None:
        """``step=None``: one final value; with ``step``: a point of a curve (MLflow history)."""
        if step is None:
            self.metrics[key] = float(value)
        else:
            self.history.setdefault(key, []).append((int(step), float(value)))

    def log_curve(self, key: str, steps, values, max_points: int = 500) -> None:
        """A whole curve at once (thinned to at most ``max_points`` evenly spaced points)."""
        pts = list(zip(steps, values))
        if len(pts) > max_points:
            idx = sorted({round(i * (len(pts) - 1) / (max_points - 1)) for i in range(max_points)})
            pts = [pts[i] for i in idx]
        for st, v in pts:
            self.log_metric(key, v, step=st)

    def log_metrics(self, metrics: Mapping[str, Any], prefix: str = "") -> None:
        for k, v in metrics.items():
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                continue
            self.log_metric(prefix + k, v)

    def log_param(self, key: str, value: Any) -> None:
        self.params[key] = value

    def set_tag(self, key: str, value: Any) -> None:
        self.tags[key] = str(value)

    def log_artifact(self, path: str | os.PathLike, artifact_path: str | None = None) -> None:
        self.artifacts.append((str(path), artifact_path))


@contextlib.contextmanager
def _locked(lock_path: Path) -> Iterator[None]:
    lock_path.parent.mkdir(parents=True, exist_ok=True)
    with open(lock_path, "a") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def _spool(stage: str, rec: Recorder, status: str, start_ms: int, root: Path) -> Path:
    """Write the run to the spool: a JSON record and frozen copies of its artifacts."""
    from onis.utils.io import atomic_write_json

    d = spool_dir(root)
    name = f"{start_ms:013d}-{os.getpid()}-{uuid.uuid4().hex[:8]}"
    arts = []
    for i, (path, apath) in enumerate(rec.artifacts):
        if os.path.isfile(path):
            dst = d / name / str(i) / os.path.basename(path)   # MLflow names an artifact by its file name
            dst.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(path, dst)
            arts.append([str(dst), apath])
    uri = tracking_uri(root)
    record = {"stage": stage, "uri": uri, "artifact_location": _artifact_location(uri, root),
              "tags": dict(rec.tags), "params": {k: str(v)[:6000] for k, v in rec.params.items()},
              "metrics": dict(rec.metrics), "history": {k: [list(p) for p in pts] for k, pts in rec.history.items()},
              "artifacts": arts, "status": status, "start_ms": start_ms, "end_ms": int(time.time() * 1000)}
    out = d / f"{name}.json"
    atomic_write_json(out, record)
    return out


def _artifact_location(uri: str, root: Path) -> str | None:
    """Artifacts beside a local store (``<root>/mlruns/onis``); a tracking server keeps its own
    (``mlflow server --artifacts-destination``): None lets the server choose."""
    if uri.split(":", 1)[0] in ("http", "https", "databricks"):
        return None
    return (root / "mlruns" / EXPERIMENT).resolve().as_uri()


def _log_record(client, r: dict) -> None:
    from mlflow.entities import Metric, Param, RunTag

    exp = client.get_experiment_by_name(EXPERIMENT)
    exp_id = exp.experiment_id if exp is not None else client.create_experiment(
        EXPERIMENT, artifact_location=r["artifact_location"])
    run = client.create_run(exp_id, start_time=r["start_ms"], tags={"mlflow.runName": r["stage"], **r["tags"]},
                            run_name=r["stage"])
    rid, now = run.info.run_id, r["end_ms"]
    params = [Param(k, v) for k, v in r["params"].items()]
    metrics = [Metric(k, v, now, 0) for k, v in r["metrics"].items()]
    for i in range(0, max(len(params), 1), 100):  # MLflow caps a batch at 100 params
        client.log_batch(rid, params=params[i:i + 100], metrics=metrics if i == 0 else [],
                         tags=[RunTag(k, v) for k, v in r["tags"].items()] if i == 0 else [])
    series = [Metric(k, v, now, st) for k, pts in r["history"].items() for st, v in pts]
    for i in range(0, len(series), 1000):  # MLflow caps a batch at 1000 metrics
        client.log_batch(rid, metrics=series[i:i + 1000])
    for path, apath in r["artifacts"]:
        if os.path.isfile(path):
            client.log_artifact(rid, path, apath)
    client.set_terminated(rid, status=r["status"], end_time=now)


def pending(root: str | os.PathLike | None = None) -> list[Path]:
    """The spooled records not yet logged, oldest first."""
    d = spool_dir(root or Path.cwd())
    return sorted(d.glob("*.json")) if d.is_dir() else []


def flush(root: str | os.PathLike | None = None, wait: bool = True) -> int:
    """Log every spooled run to MLflow (one client per store for all of them) and remove it;
    returns how many were logged.  ``wait=False`` (the background flusher): return at once if
    another flusher is already queued for the lock -- it lists the spool after getting the lock,
    so it logs this process's record too."""
    root = Path(root or Path.cwd()).resolve()
    d = spool_dir(root)
    if not pending(root):
        return 0
    n = 0
    with contextlib.ExitStack() as stack:
        if not wait:
            queue = stack.enter_context(open(d / ".queue.lock", "a"))
            try:
                fcntl.flock(queue, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                return 0
        stack.enter_context(_locked(root / "mlruns" / ".onis.lock"))
        if not wait:
            fcntl.flock(queue, fcntl.LOCK_UN)   # the next flusher may queue now
        records = pending(root)
        if not records:
            return 0
        logging.getLogger("alembic").setLevel(logging.WARNING)
        from mlflow.tracking import MlflowClient

        clients: dict = {}
        for path in records:
            try:
                r = json.loads(path.read_text())
                if r["uri"] not in clients:
                    clients[r["uri"]] = MlflowClient(tracking_uri=r["uri"])
                t0 = time.time()
                _log_record(clients[r["uri"]], r)
            except Exception as e:  # kept for the next flush
                log.warning("mlflow: could not log the spooled run %s: %s: %s", path.name, type(e).__name__, e)
                continue
            path.unlink()
            shutil.rmtree(d / path.stem, ignore_errors=True)
            n += 1
            log.info("mlflow: logged run %s (%s) to %s in %.2fs", r["stage"], r["status"], r["uri"], time.time() - t0)
    return n


def _start_flusher(root: Path) -> None:
    """A background ``flush(root, wait=False)`` that outlives the stage (its output: spool/flush.log)."""
    d = spool_dir(root)
    with open(d / "flush.log", "a") as out:
        subprocess.Popen([sys.executable, "-m", "onis.tracking", str(root)], stdin=subprocess.DEVNULL, stdout=out,
                         stderr=out, start_new_session=True, close_fds=True)


@contextlib.contextmanager
def run(stage: str, cfg=None, tags: Mapping[str, Any] | None = None) -> Iterator[Recorder]:
    """Track one stage execution (see module docstring)."""
    from onis.utils.gitinfo import git_commit

    rec = Recorder()
    rec.set_tag("stage", stage)
    rec.set_tag("git_commit", git_commit())
    if cfg is not None:
        rec.set_tag("profile", cfg.profile)
        rec.set_tag("params_hash", cfg.hash)
        rec.params.update(cfg.flat())
    for k, v in (tags or {}).items():
        rec.set_tag(k, v)
    start_ms = int(time.time() * 1000)
    status = "FAILED"
    try:
        yield rec
        status = "FINISHED"
    finally:
        if enabled():
            root = tracking_root(cfg)
            t0 = time.time()
            try:
                mode = flush_mode()
                rec_path = _spool(stage, rec, status, start_ms, root)
                if mode == "sync":
                    flush(root)
                elif mode == "detach":
                    _start_flusher(root)
                log.info("mlflow: run %s (%s) spooled to %s (%s) in %.2fs", stage, status, rec_path, mode,
                         time.time() - t0)
            except Exception as e:  # tracking must never fail a stage
                log.warning("mlflow: could not log run %s: %s: %s", stage, type(e).__name__, e)


if __name__ == "__main__":   # the background flusher: python -m onis.tracking ROOT
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    flush(sys.argv[1] if len(sys.argv) > 1 else None, wait=False)
