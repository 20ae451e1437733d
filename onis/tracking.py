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
``git_commit``, ``params_hash`` and the given tags.  Metrics and artifacts are
collected in memory and written when the stage ends, in one short transaction held
under a file lock (``mlruns/.onis.lock``): Snakemake runs jobs in parallel and concurrent
sqlite writers (or two processes creating the schema at once) would otherwise race.
Tracking never fails a stage: an MLflow error is logged as a warning.
"""

from __future__ import annotations

import contextlib
import fcntl
import logging
import os
import time
from pathlib import Path
from typing import Any, Iterator, Mapping

log = logging.getLogger(__name__)

EXPERIMENT = "onis"
os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")


def enabled() -> bool:
    return os.environ.get("ONIS_MLFLOW", "1").strip().lower() not in ("0", "false", "no", "off")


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


def _flush(stage: str, cfg, rec: Recorder, status: str, start_ms: int, root: Path) -> None:
    logging.getLogger("alembic").setLevel(logging.WARNING)
    from mlflow.entities import Metric, Param, RunTag
    from mlflow.tracking import MlflowClient

    uri = tracking_uri(root)
    client = MlflowClient(tracking_uri=uri)
    exp = client.get_experiment_by_name(EXPERIMENT)
    if exp is None:
        exp_id = client.create_experiment(EXPERIMENT, artifact_location=(root / "mlruns" / EXPERIMENT).resolve().as_uri())
    else:
        exp_id = exp.experiment_id
    run = client.create_run(exp_id, start_time=start_ms, tags={"mlflow.runName": stage, **rec.tags},
                            run_name=stage)
    rid = run.info.run_id
    now = int(time.time() * 1000)
    params = [Param(k, str(v)[:6000]) for k, v in rec.params.items()]
    metrics = [Metric(k, v, now, 0) for k, v in rec.metrics.items()]
    for i in range(0, max(len(params), 1), 100):  # MLflow caps a batch at 100 params
        client.log_batch(rid, params=params[i:i + 100],
                         metrics=metrics if i == 0 else [], tags=[RunTag(k, v) for k, v in rec.tags.items()] if i == 0 else [])
    series = [Metric(k, v, now, st) for k, pts in rec.history.items() for st, v in pts]
    for i in range(0, len(series), 1000):  # MLflow caps a batch at 1000 metrics
        client.log_batch(rid, metrics=series[i:i + 1000])
    for path, apath in rec.artifacts:
        if os.path.isfile(path):
            client.log_artifact(rid, path, apath)
    client.set_terminated(rid, status=status, end_time=now)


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
                with _locked(root / "mlruns" / ".onis.lock"):
                    _flush(stage, cfg, rec, status, start_ms, root)
                log.info("mlflow: logged run %s (%s) to %s in %.1fs", stage, status, tracking_uri(root),
                         time.time() - t0)
            except Exception as e:  # tracking must never fail a stage
                log.warning("mlflow: could not log run %s: %s: %s", stage, type(e).__name__, e)
