"""MLflow tracking server: with ``MLFLOW_TRACKING_URI=http://127.0.0.1:PORT``
(an ``mlflow server`` on a sqlite backend, started here), a stage's run -- logged before the
stage exits (``sync``) or spooled and flushed by ``onis track-flush`` as under Snakemake
(``defer``) -- lands on the server with its params, metrics, curves, tags and artifacts, and
nothing is written to the local ``mlflow.db``."""
from __future__ import annotations

import socket
import subprocess
import time
import urllib.request

import pytest

from conftest import ROOT, sm_env, tool


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def mlflow_server(tmp_path):
    port = _free_port()
    log = open(tmp_path / "server.log", "w")
    p = subprocess.Popen([tool("mlflow"), "server", "--backend-store-uri", f"sqlite:///{tmp_path / 'server.db'}",
                          "--artifacts-destination", str(tmp_path / "server-artifacts"), "--host", "127.0.0.1",
                          "--port", str(port), "--workers", "1"],
                         cwd=tmp_path, env=sm_env(tmp_path), stdout=log, stderr=subprocess.STDOUT,
                         start_new_session=True)
    url = f"http://127.0.0.1:{port}"
    try:
        deadline = time.time() + 180
        while True:
            try:
                if urllib.request.urlopen(f"{url}/health", timeout=2).status == 200:
                    break
            except OSError:
                pass
            if p.poll() is not None or time.time() > deadline:
                log.flush()
                pytest.fail(f"mlflow server did not come up:\n{(tmp_path / 'server.log').read_text()[-3000:]}")
            time.sleep(0.5)
        yield url
    finally:
        p.terminate()
        try:
            p.wait(timeout=30)
        except subprocess.TimeoutExpired:
            p.kill()
        log.close()


@pytest.mark.slow
def test_stages_log_to_a_tracking_server(tmp_path, monkeypatch, mlflow_server):
    from mlflow.tracking import MlflowClient

    from onis import tracking
    from onis.config import load_config

    work = tmp_path / "repo"
    work.mkdir()
    (work / "params.yaml").write_text((ROOT / "params.yaml").read_text())
    monkeypatch.chdir(work)
    monkeypatch.setenv("ONIS_MLFLOW", "1")
    monkeypatch.setenv("MLFLOW_TRACKING_URI", mlflow_server)
    cfg = load_config(work / "params.yaml", profile="tiny")
    art = work / "stage.log"
    for stage, mode in (("stage_sync", "sync"), ("stage_deferred", "defer")):
        monkeypatch.setenv("ONIS_MLFLOW_FLUSH", mode)
        art.write_text(f"log of {stage}")
        with tracking.run(stage, cfg) as rec:
            rec.log_metric("episodes", 16)
            rec.log_curve("loss", [0, 1, 2], [1.0, 0.5, 0.25])
            rec.log_artifact(str(art))
    assert len(tracking.pending(work)) == 1                      # the deferred run waits for the flush
    env = sm_env(tmp_path, MLFLOW_TRACKING_URI=mlflow_server, ONIS_MLFLOW="1", PYTHONPATH=ROOT)
    p = subprocess.run([tool("onis"), "track-flush"], cwd=work, env=env, capture_output=True, text=True,
                       timeout=300)
    assert p.returncode == 0, p.stdout + p.stderr
    assert not tracking.pending(work)
    assert not (work / "mlflow.db").exists()                     # nothing went to the local store

    client = MlflowClient(tracking_uri=mlflow_server)
    exp = client.get_experiment_by_name("onis")
    runs = {r.data.tags["stage"]: r for r in client.search_runs([exp.experiment_id])}
    assert sorted(runs) == ["stage_deferred", "stage_sync"]
    for stage, r in runs.items():
        assert r.info.status == "FINISHED" and r.data.tags["profile"] == "tiny"
        assert r.data.params["data.render_size"] == "64" and r.data.metrics["episodes"] == 16.0
        assert [m.value for m in client.get_metric_history(r.info.run_id, "loss")] == [1.0, 0.5, 0.25]
        local = client.download_artifacts(r.info.run_id, "stage.log", str(tmp_path / "dl" / stage))
        assert open(local).read() == f"log of {stage}"
    assert any((tmp_path / "server-artifacts").rglob("stage.log"))   # served by the server, not written here
