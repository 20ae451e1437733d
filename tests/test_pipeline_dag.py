"""One stage graph (onis/pipeline.py) -> Snakemake rules and dvc.yaml agree."""

from __future__ import annotations

import re
import subprocess
import sys

import pytest
import yaml

from conftest import ROOT, run, sm_env, tool
from onis.cli import COMMANDS
from onis.config import read_params
from onis.pipeline import GROUPS, PLOTS_DIR, STAGES, Pipeline, dvc_jobs, render_dvc_yaml

RAW = read_params(ROOT / "params.yaml")


def snakemake_jobs(tmp_path, profile: str) -> dict:
    """{(rule, outputs): shell command} from a forced dry run."""
    p = run([tool("snakemake"), "-n", "--forceall", "-p", "all", "--config", f"profile={profile}"],
            cwd=ROOT, env=sm_env(tmp_path), timeout=300)
    jobs, rule, outs = {}, None, ()
    for line in p.stdout.splitlines():
        m = re.match(r"^(?:local)?rule (\w+):$", line)
        if m:
            rule, outs = m.group(1), ()
            continue
        m = re.match(r"^\s+output: (.*)$", line)
        if m and rule:
            outs = tuple(sorted(s.strip() for s in m.group(1).split(",")))
            continue
        m = re.match(r"^Shell command: (.*)$", line)
        if m and rule:
            if m.group(1).strip() != "None":  # target rules (all, aggregates) have no command
                jobs[(rule, outs)] = m.group(1).strip()
            rule = None
    assert jobs, p.stdout[-3000:]
    return jobs


def test_committed_dvc_yaml_is_the_rendering():
    pipe = Pipeline.from_params(str(ROOT / "params.yaml"), profile=RAW["profile"], params_arg="params.yaml")
    have = (ROOT / "dvc.yaml").read_text()
    assert have == render_dvc_yaml(pipe, RAW), "dvc.yaml is stale: run `onis dvc-yaml --out dvc.yaml`"
    rc = subprocess.run([sys.executable, "-m", "onis.cli", "dvc-yaml", "--check", "dvc.yaml"], cwd=ROOT).returncode
    assert rc == 0


@pytest.mark.parametrize("profile", ["tiny", "quick"])
def test_snakemake_and_dvc_have_the_same_jobs_and_commands(tmp_path, profile):
    pipe = Pipeline.from_params(str(ROOT / "params.yaml"), profile=profile, params_arg="params.yaml")
    dvc = yaml.safe_load(render_dvc_yaml(pipe, RAW))
    want = {(j.stage, tuple(sorted(j.outs))): j.cmd for j in dvc_jobs(dvc) if j.cmd}
    got = snakemake_jobs(tmp_path, profile)
    assert got == want
    # and both are the pipeline's own job list
    assert want == {(j.stage, tuple(sorted(j.outs))): j.cmd for j in pipe.jobs() if j.cmd}
    n_cfg = len(pipe.config_ids)
    assert sum(1 for (s, _) in got if s == "generate_data") == n_cfg
    # deps agree too (DVC deps minus source dirs == Snakemake inputs == the stage's inputs)
    for j, d in zip(pipe.jobs(), dvc_jobs(dvc)):
        assert (j.stage, j.cfg, set(j.inputs)) == (d.stage, d.cfg, set(d.inputs))


def test_list_rules_are_the_stages(tmp_path):
    p = run([tool("snakemake"), "--list-rules"], cwd=ROOT, env=sm_env(tmp_path))
    rules = set(p.stdout.split())
    pipe = Pipeline.from_params(str(ROOT / "params.yaml"), profile=RAW["profile"])
    assert rules == {s.name for s in pipe.stages} | {"all"}
    assert "ablations" in rules and {s.name for s in STAGES} <= rules


def test_every_stage_has_a_cli_subcommand_and_explicit_paths():
    from onis.cli import load_command_modules

    load_command_modules()  # the subcommands of every module of onis.cli
    for profile in ("tiny", "quick"):
        _explicit_paths(Pipeline.from_params(str(ROOT / "params.yaml"), profile=profile, params_arg="params.yaml"))


def _explicit_paths(pipe):
    for st in pipe.stages:
        if st.is_aggregate:
            continue
        cmd = pipe.command(st, 3)
        assert cmd.startswith("onis ")
        assert cmd.split()[1] in COMMANDS, f"{st.name}: no `onis {cmd.split()[1]}` subcommand"
        for o in pipe.outputs(st, 3 if st.wildcard else None):
            if o.endswith(".png"):
                o = o.rsplit("/", 1)[0]  # figures: the command names their directory
            elif o.startswith(PLOTS_DIR + "/"):
                o = PLOTS_DIR            # plot data: likewise (onis.report.plots names the files)
            assert o in cmd, f"{st.name}: output {o} not explicit in `{cmd}`"
        toks = cmd.split()
        for name, paths in pipe.named_inputs(st, 3).items():   # named: --<name> PATH...
            if paths:
                i = toks.index("--" + name.replace("_", "-"))
                assert toks[i + 1:i + 1 + len(paths)] == paths, (st.name, name)
        assert f"--profile {pipe.profile}" in cmd and "--params params.yaml" in cmd and f"--stage {st.name}" in cmd
        assert f"--threads {st.threads}" in cmd and f"--log {st.log.replace('{cfg}', '3')}" in cmd


def test_one_rule_file_loops_over_the_stage_list():
    snakefile = (ROOT / "Snakefile").read_text()
    assert {s.group for s in STAGES} <= set(GROUPS)
    assert [ln for ln in snakefile.splitlines() if ln.startswith("include:")] == ['include: "workflow/rules/stages.smk"']
    assert "for _st in PIPE.stages:" in (ROOT / "workflow" / "rules" / "stages.smk").read_text()
    assert sorted(p.name for p in (ROOT / "workflow" / "rules").iterdir()) == ["stages.smk"]


def test_dvc_yaml_details():
    dvc = yaml.safe_load((ROOT / "dvc.yaml").read_text())["stages"]
    assert dvc["generate_data"]["foreach"] == list(range(13))
    assert "results/data/cfg${item}.h5" in dvc["generate_data"]["do"]["outs"]
    assert {"results/tables.md": {"cache": False}} in dvc["report"]["outs"]
    assert "ablations" in dvc
    assert "profiles.quick.data" in dvc["generate_data"]["do"]["params"]
    # params listed for DVC exist in params.yaml
    for body in dvc.values():
        for key in (body.get("do", body)).get("params", []):
            d = RAW
            for part in key.split("."):
                assert part in d, key
                d = d[part]


def test_changing_params_reruns_only_dependent_rules(tmp_path):
    """Snakemake's params trigger follows the keys each stage reads (like DVC's params)."""
    pipe = Pipeline.from_params(str(ROOT / "params.yaml"), profile="tiny")
    a = {st.name: pipe.params_hash(st) for st in STAGES if not st.is_aggregate}
    raw = yaml.safe_load((ROOT / "params.yaml").read_text())
    raw["skills"]["decoder"]["lr"] = 3e-4
    p = tmp_path / "params.yaml"
    p.write_text(yaml.safe_dump(raw))
    pipe2 = Pipeline.from_params(str(p), profile="tiny")
    changed = {st.name for st in STAGES if not st.is_aggregate and pipe2.params_hash(st) != a[st.name]}
    assert changed == {"train_skill_decoder_s_onis", "train_skill_decoder_u_onis"}
    raw["skills"]["decoder"]["lr"] = RAW["skills"]["decoder"]["lr"]
    raw["profiles"]["tiny"]["data"]["frame_stride"] = 7
    p.write_text(yaml.safe_dump(raw))
    pipe3 = Pipeline.from_params(str(p), profile="tiny")
    changed = {st.name for st in STAGES if not st.is_aggregate and pipe3.params_hash(st) != a[st.name]}
    # embedding_maps renders its rollouts every data.frame_stride steps
    assert changed == {"generate_data", "generate_annotated", "generate_eval_demos", "generate_val_demos",
                       "index_data", "report", "embedding_maps"}


def test_params_stamps_mark_exactly_the_changed_stages(tmp_path):
    """The Snakemake-side params stamps: a baseline at mtime 0, a new stamp
    (mtime now) for each stage whose params hash is new, none on a revert, reset by sync."""
    import os

    pipe = Pipeline.from_params(str(ROOT / "params.yaml"), profile="tiny")
    root = str(tmp_path)
    assert pipe.write_params_stamps(root) == []                     # first stamps: the baseline
    st = pipe.stage("train_skill_decoder_s_onis")
    stamp = os.path.join(root, pipe.params_stamp(st))
    assert os.path.getmtime(stamp) == 0 and pipe.sm_inputs(st)["onis_params_stamp"] == [pipe.params_stamp(st)]
    assert pipe.write_params_stamps(root) == []                     # unchanged: nothing
    raw = yaml.safe_load((ROOT / "params.yaml").read_text())
    raw["skills"]["decoder"]["lr"] = 3e-4
    p = tmp_path / "params.yaml"
    p.write_text(yaml.safe_dump(raw))
    pipe2 = Pipeline.from_params(str(p), profile="tiny")
    changed = set(pipe2.write_params_stamps(root))
    assert {c.split("__")[0] for c in changed} == {"train_skill_decoder_s_onis", "train_skill_decoder_u_onis"}
    assert os.path.getmtime(os.path.join(root, pipe2.params_stamp(st))) > 0
    assert pipe.write_params_stamps(root) == []                     # back to the first value: its old stamp
    assert os.path.getmtime(stamp) == 0
    pipe2.reset_params_stamps(root)                                 # `onis sync` with the new value
    assert os.listdir(os.path.dirname(stamp)) == [os.path.basename(pipe2.params_stamp(st))]
    assert os.path.getmtime(os.path.join(root, pipe2.params_stamp(st))) == 0
    assert pipe.write_params_stamps(root)                           # now the first value is the change
