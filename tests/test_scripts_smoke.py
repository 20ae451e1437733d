"""Every experiment (experiments/), benchmark (benchmarks/) and tool (tools/) runs, on the
``tiny`` profile and a few updates / episodes each, so that none rots.  Those that read a
finished run's artifacts (trained models, labels, job records) read the ``tiny_run`` fixture
(tests/conftest.py) and are ``e2e``; the scripts are the checkout's, run with the checkout's code,
and write only under ``tmp_path`` (``--out``).  ``test_every_script_is_covered`` fails on a
script that none of the tables below runs.
"""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import ROOT, sm_env

def _first_train_task() -> int:
    from onis.constants import TRAIN_TASK_IDS

    return int(TRAIN_TASK_IDS[0])


def _heldout(extra: list[str] | None = None) -> list[str]:
    """A tiny held-out-dynamics protocol (experiments/_heldout.py): 3 configs, one task, 20 updates."""
    return ["--profile", "tiny", "--train-max", "0.05", "--set", f"data.task_ids=[{_first_train_task()}]",
            "--steps", "20", "--every", "10", "--test-m", "0.3", "--episodes", "2", "--K", "1", *(extra or [])]


# script -> its arguments; {tmp}: the test's tmp_path
STANDALONE: dict[str, list[str]] = {
    "experiments/w_scale.py": ["--profile", "tiny", "--w-scale", "0.8", "--episodes", "1", "--K", "1",
                               "--out", "{tmp}/out.json"],
    "experiments/dart_expert_noise.py": ["--profile", "tiny", "--noise", "0", "0.2", "--configs", "0", "--tasks", "1",
                                         "--out", "{tmp}/out.json"],
    "experiments/long_horizon_expert.py": ["--profile", "tiny", "--orders", "1", "--steps", "20", "--m", "0",
                                           "--out", "{tmp}/out.json"],
    "experiments/long_horizon_orders.py": ["--profile", "tiny", "--out", "{tmp}/out.json"],
    "benchmarks/bench_clip.py": ["--n", "16", "--batch", "8", "--repeats", "1", "--size", "64", "--threads", "1",
                                 "--out", "{tmp}/out.json"],
    "benchmarks/bench_datagen.py": ["--profile", "tiny", "--tasks", "1", "--episodes", "1", "--out", "{tmp}/out.json"],
    "benchmarks/bench_env.py": ["--orders", "1", "--configs", "0", "--seeds", "1", "--workers", "1",
                                "--speed-steps", "200", "--speed-frames", "10", "--out", "{tmp}/out.json"],
    "benchmarks/bench_tracking.py": ["--stages", "1", "--out", "{tmp}/out.json"],
    "tools/compare_tables.py": [str(ROOT / "results" / "tables.md"), str(ROOT / "results" / "tables.md")],
    "tools/render_scene.py": ["--out-dir", "{tmp}", "--size", "64"],
    # job records of its own (the tiny run's are removed by tests/test_e2e_tiny.py's DVC emulation)
    "tools/time_budget.py": ["--repo", "{tmp}/repo", "--profile", "tiny", "--out", "{tmp}/budget.json"],
}

# script -> its arguments, run in the tiny run's directory ({run}; the default artifact paths are
# its results/)
WITH_RUN: dict[str, list[str]] = {
    "experiments/collection_noise.py": ["{heldout}", "--noise", "0.2:0.95:recorded", "--out", "{tmp}/out.json"],
    "experiments/selection_vs_heldout_dynamics.py": ["{heldout}", "--val-episodes", "2", "--out", "{tmp}/out.json"],
    "experiments/averaging_vs_continuous_h.py": ["{heldout}", "--from-step", "0", "--save", "{tmp}/ckpts.pt",
                                                 "--out", "{tmp}/out.json"],
    "experiments/decoder_switching.py": ["--profile", "tiny", "--K", "2", "--episodes", "2", "--rules", "0.3:10:12",
                                         "--ceiling", "--out", "{tmp}/out.json"],
    "experiments/finetune_steps.py": ["--profile", "tiny", "--steps", "0", "2", "--demos", "1",
                                      "--out", "{tmp}/out.json"],
    "experiments/pi_tr_offset_sweep.py": ["--profile", "tiny", "--m", "0", "0.45", "--episodes", "2", "--K", "1",
                                          "--out", "{tmp}/out.json"],
    "experiments/instruction_embeddings.py": ["--profile", "tiny", "--out", "{tmp}/out.json"],
    "experiments/u_onis_deployment.py": ["--profile", "tiny", "--K", "1", "--episodes", "2", "--out", "{tmp}/out.json"],
    "experiments/baselines_validation.py": ["--profile", "tiny", "--baseline", "bcz", "--checkpoint",
                                            "{run}/results/baselines/bcz.pt", "--models", "{run}/results", "--K", "1",
                                            "--episodes", "2", "--out", "{tmp}/out.json"],
    "experiments/baselines_context_sensitivity.py": ["--profile", "tiny", "--baseline", "dt_language", "--checkpoint",
                                                     "{run}/results/baselines/dt_language.pt", "--models",
                                                     "{run}/results", "--out", "{tmp}/out.json"],
    "experiments/true_skill_labels.py": ["--profile", "tiny", "--train", "--set", "skill_transfer.steps=20",
                                         "--set", "skill_transfer.selection.every=10", "--out", "{tmp}/out.json"],
    "benchmarks/bench_eval.py": ["--profile", "tiny", "--models", "{run}/results", "--episodes", "2", "--batch", "2", "--repeats", "1",
                                 "--validation",
                                 "--out", "{tmp}/out.json"],
    "benchmarks/bench_training.py": ["--artifacts", "{run}", "--profile", "tiny", "--warmup", "1", "--steps", "3",
                                     "--logs", "{run}/results/logs", "--before-code", str(ROOT),
                                     "--before-logs", "{run}/results/logs", "--scaling", "skill_transfer",
                                     "--out", "{tmp}/out.json"],
    "benchmarks/bench_overheads.py": ["--repo", "{run}", "--profile", "tiny", "--repeat", "1",
                                      "--out", "{tmp}/out.json"],
    "tools/compare_runs.py": ["{run}", "{run}", "--profile", "tiny"],
}

# not run here, with the reason
ELSEWHERE = {"tools/gpu_smoke.sh": "needs CUDA: tests/test_device.py runs it where a GPU is present",
             "tools/check_targets.py": "reads a finished run's metrics.json: tests/test_check_targets.py"}


def _scripts() -> set[str]:
    out = set()
    for folder, pattern in (("experiments", "*.py"), ("benchmarks", "*.py"), ("tools", "*")):
        out |= {f"{folder}/{p.name}" for p in (ROOT / folder).glob(pattern)
                if p.is_file() and not p.name.startswith("_")}
    return out


def _args(args: list[str], tmp: Path, run: Path | None = None) -> list[str]:
    out = []
    for x in args:
        if x == "{heldout}":
            out += _heldout()
        else:
            out.append(x.replace("{tmp}", str(tmp)).replace("{run}", str(run)))
    return out


def _run(script: str, args: list[str], cwd: Path, env: dict, timeout: int = 300) -> subprocess.CompletedProcess:
    env = {**env, "PYTHONPATH": str(ROOT), "ONIS_MLFLOW": "0", "OMP_NUM_THREADS": "1", "HF_HUB_OFFLINE": "1",
           "ONIS_NO_PROGRESS": "1"}
    p = subprocess.run([sys.executable, str(ROOT / script), *args], cwd=cwd, env=env, capture_output=True,
                       text=True, timeout=timeout)
    assert p.returncode == 0, f"{script} {' '.join(args)} failed ({p.returncode}):\n{p.stdout[-4000:]}\n{p.stderr[-4000:]}"
    return p


def _check_result(script: str, tmp: Path) -> None:
    """The --out file of an experiment or a benchmark: the command, the commit, the numbers."""
    out = tmp / "out.json"
    if not script.startswith(("experiments/", "benchmarks/")):
        return
    assert out.is_file(), f"{script} wrote no {out}"
    rec = json.loads(out.read_text())
    assert rec["argv"][0] == script and rec["git_commit"] and rec["date"] and rec["result"]
    if script.startswith("experiments/"):
        assert rec["experiment"] == Path(script).stem and rec["profile"] == "tiny"


def _job_records(repo: Path) -> None:
    """A checkout with three finished Snakemake job records (the fields time_budget.py reads), the
    third one in a second part of the run (after an hour with no job)."""
    import shutil

    md = repo / ".snakemake" / "metadata"
    md.mkdir(parents=True)
    shutil.copy(ROOT / "params.yaml", repo / "params.yaml")
    for i, (rule, t0, t1) in enumerate((("generate_data", 1000.0, 1060.0), ("train_s_onis", 1060.0, 1180.0),
                                        ("train_transfer_s_onis", 4780.0, 4840.0))):
        (md / f"record{i}").write_text(json.dumps({"rule": rule, "starttime": t0, "endtime": t1, "incomplete": False}))


def test_every_script_is_covered():
    covered = set(STANDALONE) | set(WITH_RUN) | set(ELSEWHERE)
    assert _scripts() == covered, {"not run by this file": sorted(_scripts() - covered),
                                   "gone": sorted(covered - _scripts())}


def test_gpu_smoke_script_parses():
    subprocess.run(["bash", "-n", str(ROOT / "tools" / "gpu_smoke.sh")], check=True)


@pytest.mark.slow
@pytest.mark.parametrize("script", sorted(STANDALONE))
def test_script_runs(script, tmp_path):
    if script == "tools/time_budget.py":
        _job_records(tmp_path / "repo")
    p = _run(script, _args(STANDALONE[script], tmp_path), tmp_path, sm_env(tmp_path))
    _check_result(script, tmp_path)
    if script == "tools/time_budget.py":
        assert "3 jobs in 2 part(s)" in p.stdout and all(g in p.stdout for g in ("data", "skills", "dynamics"))
        b = json.loads((tmp_path / "budget.json").read_text())   # the parts' spans, not the hour between
        assert b["parts"] == 2 and b["all_wall_min"] == 4.0 and b["all_job_min"] == 4.0
        assert b["groups"]["skills"] == {"jobs": 1, "job_min": 2.0, "wall_min": 2.0}
    if script == "tools/render_scene.py":
        assert (tmp_path / "scene.png").stat().st_size > 0 and (tmp_path / "long_horizon.png").stat().st_size > 0
    if script == "tools/compare_tables.py":
        assert "0 moved" in p.stdout


@pytest.mark.e2e
@pytest.mark.slow
@pytest.mark.parametrize("script", sorted(WITH_RUN))
def test_script_runs_on_the_tiny_run(script, tiny_run, tmp_path):
    repo, env, _ = tiny_run
    p = _run(script, _args(WITH_RUN[script], tmp_path, repo), repo, env)
    _check_result(script, tmp_path)
    if script == "experiments/averaging_vs_continuous_h.py":   # the seed ensembles of the saved checkpoints
        _run(script, _heldout(["--combine", str(tmp_path / "ckpts.pt"), "--from-step", "0",
                               "--out", str(tmp_path / "combined.json")]), repo, env)
        names = [r["name"] for r in json.loads((tmp_path / "combined.json").read_text())["result"]["rows"]]
        assert names[0] == "ens_seeds_selected"
    if script == "tools/compare_runs.py":
        assert " 0 differ, 0 missing" in p.stdout
    if script == "benchmarks/bench_training.py":   # every trainer timed, its matmuls found, its stage split read
        res = json.loads((tmp_path / "out.json").read_text())["result"]["trainers"]
        assert set(res) == {"domain_clip", "s_onis", "u_onis", "skill_decoder", "skill_transfer", "bcz", "dt",
                            "mgdt", "spirl"}
        for name, r in res.items():
            assert r["steps_per_s"] > 0 and r["steps_per_s_before"] > 0 and 0 < r["roofline_ratio"], name
            assert r["stage_split"]["updates"] > 0 and r["stage_s"] >= r["stage_split"]["updates"], name
        # --stage-logs-into: the same step measurements, the stage split re-read from (here: the same) logs
        _run(script, ["--stage-logs-into", str(tmp_path / "out.json"), "--logs", f"{repo}/results/logs",
                      "--out", str(tmp_path / "refreshed.json")], repo, env)
        again = json.loads((tmp_path / "refreshed.json").read_text())["result"]
        assert again["trainers"] == res and again["stage_logs"]["logs"].endswith("results/logs")

