"""End to end: the whole DAG on the tiny profile with the real commands (Snakemake, DVC)."""

from __future__ import annotations

import json
import re
import shutil
import sqlite3

import pytest
import yaml

from conftest import run, tool
from onis.envs import TRAIN_TASK_IDS

try:  # the data stages need the real dataset code
    import onis.data.generate  # noqa: F401
    HAVE_DATA = True
except Exception:  # pragma: no cover
    HAVE_DATA = False

pytestmark = [pytest.mark.e2e, pytest.mark.slow,
              pytest.mark.skipif(not HAVE_DATA, reason="onis.data.generate cannot be imported")]


def test_tiny_pipeline_outputs(tiny_run):
    repo, env, _ = tiny_run
    tables = (repo / "results" / "tables.md").read_text()
    assert "| profile | `tiny` |" in tables
    prov = json.loads((repo / "results" / "metrics.json").read_text())["provenance"]   # every job recorded its code
    assert prov["jobs"] > 100 and prov["current"] == prov["jobs"] and "STALE" not in tables, prov
    for c, m in ((0, "-0.30"), (6, "+0.00"), (12, "+0.30")):
        assert f"| config {c} | {m} | 16 |" in tables
    assert "## Semantic skills" in tables and "| S-OnIS | video |" in tables
    bb = json.loads((repo / "results" / "clip" / "backbone.json").read_text())
    assert bb["name"] in ("openai", "domain") and f"| CLIP backbone | `{bb['name']}` (" in tables
    assert json.loads((repo / "results" / "clip" / "domain_metrics.json").read_text())["training"]["steps"] > 0
    ev = json.loads((repo / "results" / "skills" / "semantic_eval.json").read_text())
    assert set(ev["encoders"]) == {"s_onis", "u_onis"}
    assert "## Table 1 (`main:visual`)" in tables and "## Table 2 (`main:language`)" in tables
    for enc in ("s_onis", "u_onis"):
        for mod in ("video", "language"):
            r = json.loads((repo / "results" / "eval" / f"onis_{enc}_{mod}.json").read_text())
            assert len(r["episodes"]) == 2 * 2 * 2 and {e["K"] for e in r["episodes"]} == {1, 2}
            assert all(0 <= e["score"] <= 1 and e["steps"] > 0 for e in r["episodes"])
    for name in ("bcz_video", "bcz_language", "dt_video", "dt_language", "mgdt_language", "spirl_video",
                 "spirl_language"):
        r = json.loads((repo / "results" / "eval" / f"{name}.json").read_text())
        assert len(r["episodes"]) == 2 * 2 * 2 and r["specs"] == "oneshot"
    for name in ("s_onis", "u_onis", "bcz", "dt", "spirl"):
        r = json.loads((repo / "results" / "eval" / f"unseen_{name}_language.json").read_text())
        assert r["specs"] == "unseen_stationary" and {e["level"] for e in r["episodes"]} == {"stationary"}
    assert "## Table `tbl:multi_dt`" in tables and "## Table `table:language_stationary`" in tables
    assert "| K | non-st. | V-SPiRL | BC-Z | U-OnIS | S-OnIS | S-OnIS w/ VQ | V-DT |" in tables   # the paper's model beside ours
    row = next(line for line in tables.splitlines() if line.startswith("| 1 | stationary |") and "(100.0) |" in line)
    assert row.count("[") >= 2                                # U-OnIS and S-OnIS cells have intervals
    assert (repo / "results" / "dynamics" / "transfer_s_onis.pt").stat().st_size > 1000
    for f in ("multistage_task.png", "expert_success.png", "oneshot_levels.png"):
        assert (repo / "paper_figures" / f).stat().st_size > 1000
    index = json.loads((repo / "results" / "data" / "index.json").read_text())
    assert len(index["files"]) == 6 and {f["kind"] for f in index["files"]} == {"train", "annotated", "eval_demos",
                                                                                 "val_demos"}
    assert "## Protocol notes" in tables and "| val | S-OnIS | language |" in tables
    assert "### Model selection (validation split)" in tables
    assert set(ev["validation"]["encoders"]) == {"s_onis", "u_onis"} and ev["validation"]["val_demos"] == 16
    assert ev["encoders"]["s_onis"]["language"]["clause_accuracy"] is not None
    # U-OnIS (skills.u_onis.hold: reward): theta's sequence at the demonstrations' rewards, beside the held one
    assert all(0 <= ev["validation"]["encoders"]["u_onis"][m]["sequence_match_rewarded"] <= 1 for m in ("video", "language"))
    for name in ("s_onis", "u_onis"):   # table:language_stationary runs the SEEN (train) tasks
        r = json.loads((repo / "results" / "eval" / f"unseen_{name}_language.json").read_text())
        assert {e["task_id"] for e in r["episodes"]} <= set(TRAIN_TASK_IDS)
    for log in ("generate_data/cfg0.log", "generate_data/cfg12.log", "index_data.log", "report.log"):
        assert "profile=tiny" in (repo / "results" / "logs" / log).read_text()
    # the ablations: every variant's column, rendered and in metrics.json
    from onis.variants import VARIANTS

    assert "## Ablations" in tables and "### `temporal_contrastive`" in tables and "### `ablation_contrastive`" in tables
    metrics = json.loads((repo / "results" / "metrics.json").read_text())
    assert {v.name for v in VARIANTS if v.group == "ablations" and v.in_profile("tiny")} | \
        {"main", "dynamics_robustness"} == set(metrics["ablations"])
    # the use cases: their tables and figures, the clean run's row from the main results
    assert "## Use cases" in tables and all(f"### `{t}`" in tables for t in
                                            ("noisyvisual", "novellanguage", "prompt_sample_efficiency"))
    assert set(metrics["ablations"]["main"]) >= {"noisyvisual", "novellanguage", "prompt_sample_efficiency"}
    for f in ("noisyvisual.png", "novellanguage.png", "prompt_sample_efficiency.png"):
        assert (repo / "paper_figures" / f).stat().st_size > 1000
    assert metrics["ablations"]["no_h"]["label"] == "OnIS wo/h"
    assert set(metrics["ablations"]["dynamics_robustness"]["methods"]) >= {"S-OnIS", "U-OnIS", "BC-Z"}
    assert "## `fig:dynamics_robustness`" in tables and "## `fig:an1` / `fig:tsne-feat-appendix`" in tables
    for f in ("dynamics_robustness.png", "tsne_maps.png"):
        assert (repo / "paper_figures" / f).stat().st_size > 1000
    maps = json.loads((repo / "results" / "variants" / "no_h" / "eval" / "embedding_maps.json").read_text())
    assert maps["kind"] == "embedding_maps" and maps["tasks"] and maps["skills"]["points"]
    # tbl: long_horizon: its own chain on the 10-object scene, K up to 10, the scene's eval orders
    from onis.constants import TASK_SETS

    lh = TASK_SETS["long_horizon"]
    for mod in ("language", "video"):
        r = json.loads((repo / "results" / "variants" / "long_horizon" / "eval" / f"onis_s_onis_{mod}.json").read_text())
        assert {e["K"] for e in r["episodes"]} == {1, 2, 10} and {e["task_id"] for e in r["episodes"]} <= set(lh.eval_ids)
        assert max(e["steps"] for e in r["episodes"]) > 150
    index = json.loads((repo / "results" / "variants" / "long_horizon" / "data" / "index.json").read_text())
    assert len(index["files"]) == 5   # 2 configs + annotated + eval demos + validation demos
    assert "### `tbl: long_horizon`" in tables and "| OnIS (Video Demonstration) |" in tables
    assert "| pi_tr with the true skills (the ceiling, ours) |" in tables and "Where the episodes fail" in tables
    lh_metrics = metrics["ablations"]["long_horizon"]
    assert {k.split(" | ")[0] for k in lh_metrics["cells"]} == {"language", "video", "true_skills"}
    ceiling = json.loads((repo / "results" / "variants" / "long_horizon" / "eval" / "ceiling_s_onis.json").read_text())
    assert ceiling["modality"] == "true_skills" and {e["task_id"] for e in ceiling["episodes"]} <= set(lh.eval_ids)
    assert set(lh_metrics["failures"]) == {"language", "video", "true_skills"}


ALPHA = ("dynamics_encoder", "contrastive_alpha", 0.5)
# read by the robustness evaluations only, whose output the ablation report reads: a real
# `dvc repro ablations` after it reruns 7 stages (the alpha change: 28, ~10-18 min on 2 cores)
ROBUSTNESS_M = ("robustness", "m", [-0.5, 0.5])


def _param_changed(repo, change=ALPHA):
    """params.yaml with ``section.key`` set to ``value``; returns the original text."""
    section, key, value = change
    alt = repo / "params.yaml"
    orig = alt.read_text()
    raw = yaml.safe_load(orig)
    raw[section][key] = value
    alt.write_text(yaml.safe_dump(raw, sort_keys=False))
    return orig


def _rerun_after(repo, change=ALPHA, target="ablations") -> set:
    """The stages a change of ``section.key`` must rerun for ``target``: the stages that read
    it, and their descendants, among the target's ancestors."""
    from onis.pipeline import Pipeline, _reads

    pipe = Pipeline.from_params(str(repo / "params.yaml"), profile="tiny")
    producer = {o.path: s.name for s in pipe.stages for o in s.outs}
    by = {s.name: s for s in pipe.stages}
    # Snakemake's `all` reads the aggregates' inputs, not the aggregate rules: every other stage
    up, todo = set(), ([target] if target != "all" else [n for n, s in by.items() if not s.is_aggregate])
    while todo:
        n = todo.pop()
        if n not in up:
            up.add(n)
            todo += [producer[p] for p in by[n].input_paths() if p in producer]
    hit = {s.name for s in pipe.stages if _reads(s, f"{change[0]}.{change[1]}")}
    for s in pipe.stages:   # topological order
        if any(producer.get(p) in hit for p in s.input_paths()):
            hit.add(s.name)
    return hit & up


def test_alpha_change_reruns_exactly_its_ablation_stages_snakemake(tiny_run):
    repo, env, _ = tiny_run
    want = _rerun_after(repo)
    assert {"train_transfer_s_onis", "train_transfer_s_onis__with_vq", "evaluate_s_onis_language__pairs_fixed1",
            "ablations"} <= want and not {"train_s_onis", "train_u_onis", "generate_data"} & want
    orig = _param_changed(repo)
    try:
        p = run([tool("snakemake"), "-n", "ablations", "--config", "profile=tiny"], cwd=repo, env=env)
        got = set(re.findall(r"^(?:local)?rule (\w+):", p.stdout, re.M))
        assert got == want, (sorted(got ^ want))
    finally:
        (repo / "params.yaml").write_text(orig)


def test_second_run_has_nothing_to_do(tiny_run):
    repo, env, _ = tiny_run
    p = run([tool("snakemake"), "-n", "all", "--config", "profile=tiny"], cwd=repo, env=env)
    assert "Nothing to be done" in p.stdout + p.stderr


def test_mlflow_runs_recorded(tiny_run):
    repo, _, _ = tiny_run
    con = sqlite3.connect(repo / "mlflow.db")
    rows = con.execute("select r.status, t.value from runs r join tags t on t.run_uuid = r.run_uuid "
                       "where t.key = 'stage'").fetchall()
    stages = sorted(v for _, v in rows)
    from onis.pipeline import Pipeline

    # one run per job of the pipeline (the label / decoder commands name their stage per encoder)
    want = [j.stage for j in Pipeline.from_params(str(repo / "params.yaml"), profile="tiny").jobs() if j.cmd]
    assert stages == sorted(want)
    assert {s for s, _ in rows} == {"FINISHED"}


def test_params_change_reruns_data(tiny_run, tmp_path):
    repo, env, _ = tiny_run
    raw = yaml.safe_load((repo / "params.yaml").read_text())
    raw["profiles"]["tiny"]["data"]["frame_stride"] = 7
    alt = repo / "params.yaml"
    orig = alt.read_text()
    try:
        alt.write_text(yaml.safe_dump(raw, sort_keys=False))
        p = run([tool("snakemake"), "-n", "all", "--config", "profile=tiny"], cwd=repo, env=env)
        out = p.stdout
        assert "generate_data" in out and "report" in out and "Nothing to be done" not in out
    finally:
        alt.write_text(orig)


def test_dvc_and_snakemake_agree_after_sync(tiny_run):
    """`onis sync`: dvc commit -f, then snakemake --touch: both report up to date."""
    repo, env, _ = tiny_run
    run(["git", "init", "-q"], cwd=repo, env=env)
    if not (repo / ".dvc").exists():
        run([tool("dvc"), "init", "-q"], cwd=repo, env=env)
    run([tool("onis"), "dvc-yaml", "--profile", "tiny", "--out", "dvc.yaml"], cwd=repo, env=env)
    run([tool("onis"), "sync", "--profile", "tiny"], cwd=repo, env=env, timeout=300)
    st = run([tool("dvc"), "status"], cwd=repo, env=env)
    assert "up to date" in st.stdout, st.stdout
    p = run([tool("snakemake"), "-n", "all", "--config", "profile=tiny"], cwd=repo, env=env)
    assert "Nothing to be done" in p.stdout + p.stderr
    # outputs that DVC made have no Snakemake record of their params (emulated: the records
    # deleted); the params stamps still rerun exactly the stages a change reaches, and nothing
    # once the value is back (item 4: one key of each kind of reader)
    shutil.rmtree(repo / ".snakemake" / "metadata", ignore_errors=True)
    for change in (("evaluation", "decoder_hold", 5), ("video_noise", "seed", 5), ("skill_transfer", "seed", 3)):
        want = _rerun_after(repo, change, "all")
        assert want and "generate_data" not in want, change
        orig = _param_changed(repo, change)
        try:
            p = run([tool("snakemake"), "-n", "all", "--config", "profile=tiny"], cwd=repo, env=env)
            got = set(re.findall(r"^(?:local)?rule (\w+):", p.stdout, re.M))
            assert got == want | {"all"}, (change, sorted(got ^ (want | {"all"})))
        finally:
            (repo / "params.yaml").write_text(orig)
        p = run([tool("snakemake"), "-n", "all", "--config", "profile=tiny"], cwd=repo, env=env)
        assert "Nothing to be done" in p.stdout + p.stderr, (change, p.stdout[-2000:])
    dry = run([tool("dvc"), "repro", "--dry", "ablations"], cwd=repo, env=env)
    assert "didn't change" in dry.stdout or "up to date" in dry.stdout, dry.stdout
    assert not re.findall(r"Running stage '([^']+)'", dry.stdout), dry.stdout
    # a change of an ablation's key: `dvc repro ablations` reruns exactly the stages Snakemake
    # does (test_alpha_change_... above: the same set for contrastive_alpha). A real run: DVC's
    # dry run lists only the stages that read the key, not their descendants; robustness.m
    # (7 stages, a descendant among them) keeps it short. Back to the original value, DVC's run
    # cache restores the original outputs
    want = _rerun_after(repo, ROBUSTNESS_M)
    assert "ablations" in want and "evaluate_robust_s_onis_language" in want and len(want) < 10
    orig = _param_changed(repo, ROBUSTNESS_M)
    try:
        p = run([tool("snakemake"), "-n", "ablations", "--config", "profile=tiny"], cwd=repo, env=env)
        assert set(re.findall(r"^(?:local)?rule (\w+):", p.stdout, re.M)) == want
        rep = run([tool("dvc"), "repro", "ablations"], cwd=repo, env=env, timeout=1800)
        got = set(re.findall(r"Running stage '([^']+)'", rep.stdout))
        assert got == want, (sorted(got ^ want))
    finally:
        (repo / "params.yaml").write_text(orig)
    run([tool("dvc"), "repro", "ablations"], cwd=repo, env=env, timeout=1800)
    st = run([tool("dvc"), "status"], cwd=repo, env=env)
    assert "up to date" in st.stdout, st.stdout


def test_imitate_writes_a_playable_video_and_trace(tiny_run, tmp_path):
    """`onis imitate` on the tiny models: an .mp4 that decodes, one trace line per step."""
    import imageio.v3 as iio

    repo, env, _ = tiny_run
    out = tmp_path / "rollout.mp4"
    p = run([tool("onis"), "imitate", "--profile", "tiny", "--instruction", "slide the puck, then push the button",
             "--level", "high", "--seed", "3", "--size", "64", "--out", str(out)], cwd=repo, env=env, timeout=300)
    assert "subtasks in order" in p.stdout
    frames = iio.imread(out, index=None)
    trace = [json.loads(x) for x in (tmp_path / "rollout.trace.jsonl").read_text().splitlines()]
    assert frames.ndim == 4 and frames.shape[-1] == 3 and len(frames) == len(trace) + 1
    assert {t["skill_name"] for t in trace} <= {"slide puck", "push button"}
    assert all(k in trace[0] for k in ("dynamics_code", "n_completed", "w", "decoder_p"))
    # a demonstration video (frames array) through the same front door
    np_frames = tmp_path / "demo.npy"
    import numpy as np

    np.save(np_frames, frames[::5])
    run([tool("onis"), "imitate", "--profile", "tiny", "--video", str(np_frames), "--task", "slide the puck",
         "--size", "64", "--out", str(tmp_path / "v.mp4")], cwd=repo, env=env, timeout=300)
    assert (tmp_path / "v.mp4").stat().st_size > 1000
    # the same video corrupted first (noisyvisual's cutout), and free text once --task names the
    # subtasks (words no training text has: "shove", "hockey", "sideways")
    run([tool("onis"), "imitate", "--profile", "tiny", "--video", str(np_frames), "--task", "slide the puck",
         "--noise", "cutout", "--size", "64", "--out", str(tmp_path / "n.mp4")], cwd=repo, env=env, timeout=300)
    assert (tmp_path / "n.mp4").stat().st_size > 1000
    free = run([tool("onis"), "imitate", "--profile", "tiny", "--task", "slide puck", "--instruction",
                "shove the hockey puck sideways", "--size", "64", "--out", str(tmp_path / "f.mp4")],
               cwd=repo, env=env, timeout=300)
    assert "task ['slide puck']" in free.stdout
    # bad inputs: a clear message and exit code 2
    bad = run([tool("onis"), "imitate", "--profile", "tiny", "--instruction", "juggle the teapot",
               "--out", str(tmp_path / "x.mp4")], cwd=repo, env=env, check=False)
    assert bad.returncode == 2 and "juggle" in bad.stderr
    none = run([tool("onis"), "imitate", "--profile", "tiny", "--instruction", "open the door", "--models",
                str(tmp_path / "nothing"), "--out", str(tmp_path / "y.mp4")], cwd=repo, env=env, check=False)
    assert none.returncode == 2 and "train it first" in none.stderr
