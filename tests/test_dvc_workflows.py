"""DVC as users use it, on a copy of the finished `tiny` run:

- ``dvc metrics show`` lists results/metrics.json; ``dvc plots show`` renders the report's plot
  data (one line per model: the training loss, the validation score, K = 1 success by level);
- a remote workflow: ``dvc push`` to a local remote, a fresh ``git clone``, ``dvc pull``; then
  ``dvc status`` and (after ``onis sync``) ``snakemake -n all`` have nothing to do;
- ``dvc exp run -S key=value`` reruns the stages that read the key and ``dvc exp show`` lists
  the experiment with its param and its metrics.
"""
from __future__ import annotations

import csv
import json
import shutil

import pytest

from conftest import run, tool

pytestmark = [pytest.mark.e2e, pytest.mark.slow]

GIT_ID = {"GIT_AUTHOR_NAME": "onis-test", "GIT_AUTHOR_EMAIL": "t@example.org",
          "GIT_COMMITTER_NAME": "onis-test", "GIT_COMMITTER_EMAIL": "t@example.org"}


def _copy_run(src, dst):
    """The finished run without its MLflow store and Snakemake's locks (a user's clone has neither)."""
    return shutil.copytree(src, dst, symlinks=True,
                           ignore=shutil.ignore_patterns("mlruns", "mlflow.db", ".git", "locks", "incomplete"))


def _nothing_to_do(out: str) -> bool:
    return "nothing to be done" in out.lower()


def test_dvc_metrics_plots_remote_and_experiments(tiny_run, tmp_path):
    src, env, _ = tiny_run
    env = {**env, **GIT_ID, "ONIS_MLFLOW": "0"}
    repo = _copy_run(src, tmp_path / "origin")
    dvc, onis, sm = tool("dvc"), tool("onis"), tool("snakemake")
    run(["git", "init", "-q", "-b", "main"], cwd=repo, env=env)
    if not (repo / ".dvc").exists():
        run([dvc, "init", "-q"], cwd=repo, env=env)
    run([onis, "dvc-yaml", "--profile", "tiny", "--out", "dvc.yaml"], cwd=repo, env=env)
    # the report's plot data (every declared file written, from the artifacts)
    plots = sorted((repo / "results" / "plots").rglob("*.csv"))
    assert {p.parent.name for p in plots} == {"training", "validation", "oneshot"}
    with open(repo / "results/plots/oneshot/onis_s_onis_language.csv") as f:
        rows = list(csv.DictReader(f))
    metrics = json.loads((repo / "results/metrics.json").read_text())
    want = metrics["oneshot"]["S-OnIS"]["language"]["K1"]
    assert {r["level"]: float(r["K1"]) for r in rows} == pytest.approx(want)
    run([onis, "sync", "--profile", "tiny"], cwd=repo, env=env, timeout=1200)   # dvc commit -f: dvc.lock
    run(["git", "add", "-A"], cwd=repo, env=env)
    run(["git", "commit", "-qm", "tiny run"], cwd=repo, env=env)

    ms = json.loads(run([dvc, "metrics", "show", "--json"], cwd=repo, env=env).stdout)
    shown = next(iter(ms.values()))["data"]["results/metrics.json"]["data"]
    assert shown["oneshot"]["S-OnIS"]["language"]["K1"] == want
    ps = json.loads(run([dvc, "plots", "show", "--json"], cwd=repo, env=env).stdout)["data"]
    series = {}
    for pid in ("training_loss", "validation_score", "oneshot_K1"):
        assert pid in ps, sorted(ps)
        (entry,) = ps[pid]
        series[pid] = {v["filename"] for v in entry["content"]["data"]["values"]}   # one line per model
        assert entry["content"]["encoding"]["color"]["field"] == "filename"          # .dvc/plots/onis_lines.json
    assert {"transfer_s_onis.csv", "bcz.csv"} <= series["training_loss"]
    assert {"onis_s_onis_language.csv", "ceiling_s_onis.csv", "bcz_video.csv"} <= series["oneshot_K1"]
    assert ps["paper_figures/training_curves.png"][0]["type"] == "image"          # the figures as image plots

    # remote: push, clone afresh, pull; both engines then have nothing to do
    remote = tmp_path / "remote"
    run([dvc, "remote", "add", "-d", "local", str(remote)], cwd=repo, env=env)
    run(["git", "commit", "-qam", "remote"], cwd=repo, env=env)
    run([dvc, "push", "-q"], cwd=repo, env=env, timeout=900)
    clone = tmp_path / "clone"
    run(["git", "clone", "-q", str(repo), str(clone)], cwd=tmp_path, env=env)
    cenv = {**env, "PYTHONPATH": str(clone)}
    assert not (clone / "results/data/index.json").exists()
    run([dvc, "pull", "-q"], cwd=clone, env=cenv, timeout=900)
    assert (clone / "results/data/index.json").read_bytes() == (repo / "results/data/index.json").read_bytes()
    st = run([dvc, "status"], cwd=clone, env=cenv, timeout=900)
    assert "up to date" in st.stdout, st.stdout[-3000:]
    run([onis, "sync", "--profile", "tiny", "--no-dvc"], cwd=clone, env=cenv, timeout=1200)
    dry = run([sm, "-n", "all", "--config", "profile=tiny"], cwd=clone, env=cenv, timeout=900)
    assert _nothing_to_do(dry.stdout + dry.stderr), (dry.stdout + dry.stderr)[-3000:]

    # an experiment: `dvc exp run -S` reruns what reads the key; `dvc exp show` lists it
    exp = run([dvc, "exp", "run", "-n", "bins", "-S", "robustness.bins=[0.0,0.3,0.6]"], cwd=clone, env=cenv, timeout=1800)
    assert "Running stage 'report'" in exp.stdout and "Running stage 'generate_data" not in exp.stdout, exp.stdout[-3000:]
    table = json.loads(run([dvc, "exp", "show", "--json"], cwd=clone, env=cenv).stdout)
    exps = [e for commit in table for e in (commit.get("experiments") or [])]
    names = {e.get("name") for e in exps}
    assert "bins" in names, json.dumps(table)[:3000]
    (ours,) = [e for e in exps if e.get("name") == "bins"]
    rev = ours["revs"][0]["data"]
    assert rev["params"]["params.yaml"]["data"]["robustness"]["bins"] == [0.0, 0.3, 0.6]
    assert "oneshot" in rev["metrics"]["results/metrics.json"]["data"]
