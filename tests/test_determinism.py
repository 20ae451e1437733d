"""Determinism: every stage that trains or samples gives byte-identical outputs when its
command is rerun on the same machine with the same threads (docs/pipeline.md, "Determinism").

Reuses the session's tiny run (``tiny_run`` in conftest.py): one job of each such stage
(one config of the wildcard stages) reruns its exact command -- taken from the pipeline
definition, ``onis.pipeline.Pipeline`` -- in a mirror of the run's repo copy (the same
relative paths; every ``results/`` file but the job's own outputs and log is a symlink to
the run's), and each output's sha256 must equal the run's.  The reruns go two at a time
(the thread counts of the commands add up to at most 2).  Every train / sample stage is
rerun; none is skipped (``-k <stage>`` reruns only the selected ones).  To try a change on
an existing tiny run: ``ONIS_TINY_RUN=<its repo copy> pytest tests/test_determinism.py``.
"""
from __future__ import annotations

import shlex
import subprocess
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from onis.pipeline import STAGES, Pipeline
from onis.utils.io import file_sha256

pytestmark = [pytest.mark.e2e, pytest.mark.slow]

# stages that neither train nor sample: deterministic transforms of their inputs
# (index_data: validation + JSON; resolve_backbone: a record; report: tables and figures,
# with the date of the run in tables.md)
NOT_SAMPLING = {"index_data", "resolve_backbone", "report"}
RERUN_STAGES = [st.name for st in STAGES if not st.is_aggregate and st.name not in NOT_SAMPLING]
SLOTS = 2  # cores of the CI runner


def _mirror(repo: Path, dst: Path, job) -> None:
    """``dst`` looks like ``repo`` to ``job``'s command: params.yaml and every results/ file
    (implicit inputs included, e.g. the domain checkpoint backbone.json names) as
    symlinks, except the job's outputs and log, which the command writes itself."""
    own = {repo / p for p in (*job.outs, job.log)}
    dst.mkdir(parents=True)
    (dst / "params.yaml").symlink_to(repo / "params.yaml")
    for f in (repo / "results").rglob("*"):
        if f.is_file() and f not in own and "logs" not in f.relative_to(repo).parts:
            t = dst / f.relative_to(repo)
            t.parent.mkdir(parents=True, exist_ok=True)
            t.symlink_to(f)
    for p in (*job.outs, job.log):
        (dst / p).parent.mkdir(parents=True, exist_ok=True)


class _Slots:
    """At most ``n`` threads of commands at a time (a ``--threads 2`` job runs alone)."""

    def __init__(self, n: int):
        self.free, self.cond = n, threading.Condition()

    def __call__(self, k: int):
        slots = self

        class _Ctx:
            def __enter__(self):
                with slots.cond:
                    slots.cond.wait_for(lambda: slots.free >= k)
                    slots.free -= k

            def __exit__(self, *exc):
                with slots.cond:
                    slots.free += k
                    slots.cond.notify_all()

        return _Ctx()


def _selected_stages(pytest_run) -> list[str]:
    """The stages of the collected ``test_rerun_gives_identical_bytes`` items (``-k`` selects)."""
    out = [it.callspec.params["stage"] for it in pytest_run.items
           if getattr(it, "originalname", None) == "test_rerun_gives_identical_bytes"]
    return out or RERUN_STAGES


@pytest.fixture(scope="module")
def reruns(tiny_run, tmp_path_factory, request):
    """{stage: (job, {output: (sha256 of the run, sha256 of the rerun)}, seconds, error)}."""
    repo, env, _ = tiny_run
    selected = _selected_stages(request.session)
    env = dict(env, ONIS_MLFLOW="0", ONIS_NO_PROGRESS="1")  # the run's mlflow.db stays as it was
    pipe = Pipeline.from_params(str(repo / "params.yaml"), profile="tiny", params_arg="params.yaml")
    by_stage = {st.name: st for st in STAGES}
    jobs = {}
    for j in pipe.jobs():
        if j.stage in selected and j.stage not in jobs:  # wildcard stages: the first config only
            jobs[j.stage] = j
    assert set(jobs) == set(selected)
    base = tmp_path_factory.mktemp("rerun")
    slots = _Slots(SLOTS)

    def rerun(name):
        job, threads = jobs[name], min(SLOTS, by_stage[name].threads)
        work = base / name
        _mirror(repo, work, job)
        with slots(threads):
            t0 = time.time()
            p = subprocess.run(shlex.split(job.cmd), cwd=work, env=env, capture_output=True, text=True, timeout=900)
            dt = time.time() - t0
        if p.returncode:
            return job, {}, dt, f"rc {p.returncode}:\n{p.stderr[-4000:]}"
        return job, {o: (file_sha256(repo / o), file_sha256(work / o)) for o in job.outs}, dt, None

    # longest first (the domain CLIP and the data), so the two slots stay busy to the end
    first = ("train_domain_clip", "generate_data", "domain_corpus", "generate_annotated", "generate_eval_demos")
    order = sorted(jobs, key=lambda s: (s not in first, first.index(s) if s in first else 0))
    with ThreadPoolExecutor(SLOTS) as ex:
        out = dict(zip(order, ex.map(rerun, order)))
    print("\nrerun seconds: " + ", ".join(f"{s} {out[s][2]:.0f}" for s in order))
    return out


@pytest.mark.parametrize("stage", RERUN_STAGES)
def test_rerun_gives_identical_bytes(reruns, stage):
    job, hashes, _, err = reruns[stage]
    assert err is None, f"{stage}: rerun of `{job.cmd}` failed: {err}"
    assert set(hashes) == set(job.outs)
    diff = {o: h for o, h in hashes.items() if h[0] != h[1]}
    assert not diff, f"{stage}: `{job.cmd}` rerun gives other bytes: " + ", ".join(
        f"{o} {a[:12]} != {b[:12]}" for o, (a, b) in diff.items())
