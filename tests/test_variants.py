"""Variants as data (onis/variants.py): one table entry -> the copies of exactly the stages
its overrides reach, in both engines, reusing every other artifact."""
from __future__ import annotations

import re

import pytest
import yaml

from conftest import ROOT, run, sm_env, tool
from onis.pipeline import STAGES, Pipeline, dvc_jobs, render_dvc_yaml
from onis.variants import VARIANTS, Variant

PARAMS = str(ROOT / "params.yaml")
STEPS = Variant("more_steps", {"skill_transfer.steps": 7}, targets=("evaluate_s_onis_video",), group="ablations")


def _pipe(profile="tiny", extra=()):
    return Pipeline.from_params(PARAMS, profile=profile, params_arg="params.yaml", variants=(*VARIANTS, *extra))


def test_one_entry_adds_exactly_the_downstream_stages():
    base, pipe = _pipe(), _pipe(extra=(STEPS,))
    new = {s.name for s in pipe.stages} - {s.name for s in base.stages}
    # skill_transfer.steps is read by train_transfer only; the target needs the S-OnIS chain
    assert new == {"train_transfer_s_onis__more_steps", "evaluate_s_onis_video__more_steps"}
    tr, ev = pipe.stage("train_transfer_s_onis__more_steps"), pipe.stage("evaluate_s_onis_video__more_steps")
    assert tr.outs[0].path == "results/variants/more_steps/dynamics/transfer_s_onis.pt"
    assert ev.inputs["transfer_s_onis"] == tr.outs[0].path                 # the copy feeds the copy
    assert ev.inputs["s_onis"] == "results/skills/s_onis.pt"                # everything else is reused
    assert ev.inputs["emb"] == "results/clip/emb_eval_demos.h5"
    cmd = pipe.command(ev)
    assert cmd.endswith("--set skill_transfer.steps=7") and "--stage evaluate_s_onis_video__more_steps" in cmd
    # the variant's result joins its aggregate; the main stages are untouched
    assert ev.outs[0].path in pipe.inputs(pipe.stage("ablations"))
    assert {s.name: pipe.command(s) for s in STAGES if s.name != "ablations"} == \
        {s.name: base.command(s) for s in STAGES if s.name != "ablations"}
    # its params hash sees the override (Snakemake's params trigger), the main stage's does not
    assert pipe.params_hash(tr) != pipe.params_hash(pipe.stage("train_transfer_s_onis"))
    assert pipe.params_hash(ev) == pipe.params_hash(pipe.stage("evaluate_s_onis_video"))


def test_both_engines_get_the_variant(tmp_path, monkeypatch):
    pipe = _pipe(extra=(STEPS,))
    dvc = yaml.safe_load(render_dvc_yaml(pipe))
    assert {"train_transfer_s_onis__more_steps", "evaluate_s_onis_video__more_steps"} <= set(dvc["stages"])
    want = {(j.stage, j.outs): j.cmd for j in pipe.jobs() if j.cmd}
    assert want == {(j.stage, j.outs): j.cmd for j in dvc_jobs(dvc) if j.cmd}
    # Snakemake: the same Snakefile with the extra entry in the table (a copy of the repo's
    # workflow that appends it), then a forced dry run lists its rules with the same commands
    wf = tmp_path / "wf"
    wf.mkdir()
    for name in ("Snakefile", "params.yaml"):
        (wf / name).write_text((ROOT / name).read_text())
    (wf / "workflow" / "rules").mkdir(parents=True)
    stages = (ROOT / "workflow" / "rules" / "stages.smk").read_text()
    (wf / "workflow" / "rules" / "stages.smk").write_text(stages)
    sf = (wf / "Snakefile").read_text().replace(
        'PIPE = Pipeline.from_params("params.yaml", profile=config.get("profile"))',
        'from onis.variants import VARIANTS, Variant\n'
        'PIPE = Pipeline.from_params("params.yaml", profile=config.get("profile"), variants=(*VARIANTS, '
        'Variant("more_steps", {"skill_transfer.steps": 7}, targets=("evaluate_s_onis_video",))))')
    assert sf != (wf / "Snakefile").read_text()
    (wf / "Snakefile").write_text(sf)
    p = run([tool("snakemake"), "-n", "--forceall", "-p", "all", "--config", "profile=tiny"], cwd=wf,
            env=sm_env(tmp_path), timeout=300)
    shells = dict(re.findall(r"^(?:local)?rule (\w+__more_steps):.*?^Shell command: (.*?)$", p.stdout, re.S | re.M))
    assert shells == {s: c for (s, _), c in want.items() if s.endswith("__more_steps")}


def test_seed_variants_replicate_every_method_of_the_main_tables():
    from onis.variants import TABLE_EVALS

    pipe = _pipe("quick")
    copies = [s for s in pipe.stages if s.variant == "seed1"]
    names = {s.name.split("__")[0] for s in copies}
    assert names >= {"train_domain_clip", "embed_frames", "train_s_onis", "train_u_onis", "train_transfer_s_onis",
                     "evaluate_u_onis_language", "train_bcz", "train_mgdt_language", "evaluate_spirl_video",
                     "evaluate_unseen_dt_language", "evaluate_ceiling_s_onis"}
    # no data stage, no corpus, no ablation: they do not read the seeds
    assert not names & {"generate_data", "domain_corpus", "index_data", "evaluate_robust_bcz_language"}
    for s in copies:
        assert all(o.path.startswith("results/seeds/seed1/") for o in s.outs)
        assert s.sets == ("clip.domain.seed=1", "skills.seed=1", "skill_transfer.seed=1", "baselines.seed=1")
    # the seeds replicate exactly the evaluations behind the report's main cells, and the report reads them
    report, producer = pipe.stage("report"), {o.path: s.name for s in pipe.stages for o in s.outs}
    assert {producer[p] for p in report.inputs["oneshot"]} == set(TABLE_EVALS)
    assert sorted(report.inputs["seeds"]) == sorted(pipe.stage("seed_spread").inputs["replicates"])
    assert {p.replace("results/seeds/seed2/", "results/") for p in report.inputs["seeds"] if "/seed2/" in p} \
        == set(report.inputs["oneshot"])
    assert not [s for s in _pipe("tiny").stages if s.variant and s.variant.startswith("seed")]   # not in the CI's tiny run


@pytest.mark.parametrize("bad, msg", [
    (Variant("typo", {"skill_transfer.stepz": 7}), "skill_transfer.stepz: unknown key 'stepz'"),
    (Variant("bad_value", {"skill_transfer.steps": -3}, targets=("evaluate_s_onis_video",)), "skill_transfer.steps"),
    (Variant("bad_target", {"skill_transfer.steps": 3}, targets=("evaluate_nothing",)), "unknown target"),
    (Variant("bad_group", {"skill_transfer.steps": 3}, group="train_bcz"), "no aggregate"),
])
def test_a_bad_variant_fails_at_once(bad, msg):
    with pytest.raises(Exception, match=msg):
        _pipe(extra=(bad,))
