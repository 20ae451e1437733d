"""Faults (issue 15, item 6): ``kill -9`` in the middle of ``generate_data``,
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
from test_determinism import _mirror, sha256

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
        assert sha256(work / o) == sha256(repo / o), f"{stage}: {o} differs after kill -9 and rerun"
