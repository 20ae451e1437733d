"""Faults: ``kill -9`` in the middle of ``generate_data``,
``train_transfer`` and ``evaluate_*``, then run the command again -- nothing half-written is
ever visible under an output's final name, and the rerun completes with the bytes of the
uninterrupted run.

Reuses the session's tiny run and the mirrors of ``tests/test_determinism.py`` (the job's
exact command, every other ``results/`` file a symlink to the run's)."""
from __future__ import annotations

import os
import shlex
import signal
import subprocess
import time

import pytest

from onis.pipeline import Pipeline
from onis.utils.io import file_sha256
from test_determinism import _mirror

pytestmark = [pytest.mark.e2e, pytest.mark.slow]

KILLED = ("generate_data", "train_transfer_s_onis", "evaluate_s_onis_language")


def _started(log, proc, timeout=300.0) -> bool:
    """Wait until the command has logged its start (config loaded, work begun)."""
    t0 = time.time()
    while time.time() - t0 < timeout and proc.poll() is None:
        if log.exists() and "params_hash=" in log.read_text(errors="replace"):
            return True
        time.sleep(0.2)
    return False


@pytest.mark.parametrize("stage", KILLED)
def test_kill_9_leaves_no_half_written_output_and_the_rerun_completes(tiny_run, tmp_path, stage):
    repo, env, _ = tiny_run
    env = dict(env, ONIS_MLFLOW="0", ONIS_NO_PROGRESS="1")
    pipe = Pipeline.from_params(str(repo / "params.yaml"), profile="tiny", params_arg="params.yaml")
    job = next(j for j in pipe.jobs() if j.stage == stage)
    work = tmp_path / "work"
    _mirror(repo, work, job)
    proc = subprocess.Popen(shlex.split(job.cmd), cwd=work, env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    try:
        assert _started(work / job.log, proc), f"{stage}: the command did not start"
        time.sleep(1.0)                                  # into the work: data, training, rollouts
        assert proc.poll() is None, f"{stage}: finished before the kill (rc {proc.returncode})"
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == -signal.SIGKILL
    assert not [o for o in job.outs if (work / o).exists()], f"{stage}: a killed run left an output"
    p = subprocess.run(shlex.split(job.cmd), cwd=work, env=env, capture_output=True, text=True, timeout=900)
    assert p.returncode == 0, p.stderr[-3000:]
    for o in job.outs:
        assert file_sha256(work / o) == file_sha256(repo / o), f"{stage}: {o} differs after kill -9 and rerun"


def _would_run(out: str) -> set[str]:
    """The rules of a `snakemake -n` job-stats table."""
    rules, on = set(), False
    for line in out.splitlines():
        parts = line.split()
        if parts[:2] == ["job", "count"]:
            on = True
        elif on and len(parts) == 2 and parts[1].isdigit():
            if parts[0] == "total":
                break
            rules.add(parts[0])
    return rules


def _kill_group_when_started(cmd, cwd, env, log):
    proc = subprocess.Popen(cmd, cwd=cwd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)    # its own process group: the engine and its job
    try:
        assert _started(log, proc), f"{cmd}: the job did not start"
        time.sleep(1.0)
        assert proc.poll() is None, f"{cmd}: finished before the kill"
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)


def test_kill_9_under_snakemake_and_dvc_reruns_only_the_killed_job(tiny_run, tmp_path):
    """The engines killed with their job (the whole process group): after `snakemake --unlock`,
    Snakemake's rerun redoes the evaluation and nothing else is out of date (at most its
    consumers: report, aggregates); DVC's rerun of
    a killed `generate_data@0` restores the same bytes, after which every stage is up to date."""
    import shutil

    from conftest import tool

    src, env, _ = tiny_run
    env = dict(env, ONIS_MLFLOW="0", ONIS_NO_PROGRESS="1")
    repo = shutil.copytree(src, tmp_path / "repo", symlinks=True,
                           ignore=shutil.ignore_patterns("mlruns", "mlflow.db", ".git", "locks", "incomplete"))
    sm, dvc, onis = tool("snakemake"), tool("dvc"), tool("onis")
    subprocess.run(["git", "init", "-q"], cwd=repo, env=env, check=True)
    if not (repo / ".dvc").exists():
        subprocess.run([dvc, "init", "-q"], cwd=repo, env=env, check=True)
    subprocess.run([onis, "dvc-yaml", "--profile", "tiny", "--out", "dvc.yaml"], cwd=repo, env=env, check=True)
    sync = subprocess.run([onis, "sync", "--profile", "tiny"], cwd=repo, env=env, capture_output=True, text=True,
                          timeout=1200)
    assert sync.returncode == 0, sync.stderr[-3000:]

    # Snakemake: kill -9 the engine and its job in the middle of an evaluation
    out, log = "results/eval/onis_s_onis_language.json", repo / "results/logs/evaluate_s_onis_language.log"
    log.unlink(missing_ok=True)
    _kill_group_when_started([sm, "-j1", "--forcerun", "evaluate_s_onis_language", out, "--config", "profile=tiny"],
                             repo, env, log)
    assert not (repo / out).exists() or file_sha256(repo / out) == file_sha256(src / out), "a half-written evaluation"
    # as after any crash: release the lock the killed engine left, rerun what was incomplete
    subprocess.run([sm, "--unlock", "--config", "profile=tiny"], cwd=repo, env=env, check=True, capture_output=True)
    p = subprocess.run([sm, "-j2", out, "--rerun-incomplete", "--config", "profile=tiny"], cwd=repo, env=env,
                       capture_output=True, text=True, timeout=1200)
    assert p.returncode == 0, p.stderr[-3000:]
    assert file_sha256(repo / out) == file_sha256(src / out)
    dry = subprocess.run([sm, "-n", "all", "--config", "profile=tiny"], cwd=repo, env=env, capture_output=True,
                         text=True, timeout=600)
    stale = _would_run(dry.stdout + dry.stderr)
    pipe = Pipeline.from_params(str(repo / "params.yaml"), profile="tiny", params_arg="params.yaml")
    consumers = {st.name for st in pipe.stages if st.is_aggregate} | {"report", "all", "seed_spread"}
    # (Snakemake compares the checksum of a small input whose mtime moved: the same bytes rerun nothing)
    assert stale <= consumers, f"rerun beyond the evaluation's consumers: {sorted(stale - consumers)}"

    # DVC: kill -9 `dvc repro` in the middle of generate_data@0, then repro it again
    subprocess.run([onis, "sync", "--profile", "tiny"], cwd=repo, env=env, check=True, capture_output=True,
                   timeout=1200)
    data, log = "results/data/cfg0.h5", repo / "results/logs/generate_data/cfg0.log"
    log.unlink(missing_ok=True)
    _kill_group_when_started([dvc, "repro", "-s", "-f", "generate_data@0"], repo, env, log)
    assert not (repo / data).exists() or file_sha256(repo / data) == file_sha256(src / data), "a half-written dataset"
    p = subprocess.run([dvc, "repro", "-s", "generate_data@0"], cwd=repo, env=env, capture_output=True, text=True,
                       timeout=1200)
    assert p.returncode == 0, (p.stdout + p.stderr)[-3000:]
    assert file_sha256(repo / data) == file_sha256(src / data)
    st = subprocess.run([dvc, "status"], cwd=repo, env=env, capture_output=True, text=True, timeout=600)
    assert "up to date" in st.stdout, st.stdout[-3000:]
