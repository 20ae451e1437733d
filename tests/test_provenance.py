"""Provenance: each stage job records the code and params that made its outputs, and the
report names every job upstream of it whose record does not match the code and params now."""
from __future__ import annotations

import os
import shutil

import pytest

from conftest import ROOT


@pytest.fixture(scope="module")
def pipe():
    from onis.pipeline import Pipeline

    return Pipeline.from_params(str(ROOT / "params.yaml"), profile="tiny")


def _fake_run(pipe, root):
    """Write the record every job upstream of the report would write, against the code under ``root``."""
    from onis.utils import provenance as prov

    for st in pipe.upstream("report"):
        code = prov.code_hash(st.code, root)
        for c in (pipe.stage_config_ids(st) if st.wildcard else (None,)):
            prov.write_record(os.path.join(root, st.provenance.replace("{cfg}", str(c))), st.name, code,
                              pipe.params_hash(st), "abc123")


def test_code_hash_follows_the_bytes_and_the_paths(tmp_path):
    from onis.utils.provenance import code_hash

    (tmp_path / "pkg" / "__pycache__").mkdir(parents=True)
    (tmp_path / "pkg" / "a.py").write_text("x = 1\n")
    h = code_hash(["pkg"], tmp_path)
    (tmp_path / "pkg" / "__pycache__" / "a.cpython.pyc").write_bytes(b"junk")
    assert code_hash(["pkg"], tmp_path) == h             # caches do not count
    (tmp_path / "pkg" / "a.py").write_text("x = 2\n")
    assert code_hash(["pkg"], tmp_path) != h             # one byte does
    (tmp_path / "pkg" / "a.py").write_text("x = 1\n")
    assert code_hash(["pkg"], tmp_path) == h
    (tmp_path / "pkg" / "a.py").rename(tmp_path / "pkg" / "b.py")
    assert code_hash(["pkg"], tmp_path) != h             # so does a file's name


def test_the_report_names_the_jobs_a_code_change_left_stale(pipe, tmp_path):
    from onis.utils.provenance import summary

    shutil.copytree(ROOT / "onis", tmp_path / "onis", ignore=shutil.ignore_patterns("__pycache__"))
    _fake_run(pipe, tmp_path)
    jobs = pipe.provenance("report", tmp_path)
    assert jobs and all(j["status"] == "current" for j in jobs.values())
    assert summary(jobs)["commits"] == ["abc123"]
    with open(tmp_path / "onis" / "baselines" / "bcz.py", "a") as f:
        f.write("# a change\n")
    jobs = pipe.provenance("report", tmp_path)
    stale = {k for k, j in jobs.items() if j["status"] == "stale_code"}
    assert "train_bcz" in stale and "evaluate_bcz_video" in stale
    assert jobs["train_s_onis"]["status"] == jobs["generate_data/cfg0"]["status"] == "current"   # not the baselines' code
    os.remove(tmp_path / pipe.stage("train_s_onis").provenance)
    assert pipe.provenance("report", tmp_path)["train_s_onis"]["status"] == "missing"


def test_a_changed_param_makes_its_stages_stale(pipe, tmp_path):
    from onis.pipeline import Pipeline

    shutil.copytree(ROOT / "onis", tmp_path / "onis", ignore=shutil.ignore_patterns("__pycache__"))
    _fake_run(pipe, tmp_path)
    params = (ROOT / "params.yaml").read_text().replace("  ema: 0.999                  # exponential moving average "
                                                         "of the weights; the EMA is the deployed model",
                                                         "  ema: 0.99   # changed", 1)
    assert params != (ROOT / "params.yaml").read_text()
    (tmp_path / "params.yaml").write_text(params)
    other = Pipeline.from_params(str(tmp_path / "params.yaml"), profile="tiny")
    jobs = other.provenance("report", tmp_path)
    stale = {k for k, j in jobs.items() if j["status"] == "stale_params"}
    assert "train_bcz" in stale and "train_s_onis" not in stale


def test_a_stage_command_writes_the_record_the_report_expects(pipe, tmp_path):
    """The CLI side (onis.cli.base.write_provenance, hashing the checkout it runs in) and the
    report side (Pipeline.provenance) agree on a job they both see."""
    from onis.cli.base import write_provenance
    from onis.config import load_config
    from onis.utils import provenance as prov

    st = pipe.stage("train_bcz")
    path = tmp_path / "rec.json"
    cwd = os.getcwd()
    os.chdir(ROOT)
    try:
        write_provenance(str(path), st.name, load_config(str(ROOT / "params.yaml"), profile="tiny"))
    finally:
        os.chdir(cwd)
    rec = prov.read_record(str(path))
    assert rec["stage"] == "train_bcz"
    assert prov.status(rec, prov.code_hash(st.code, ROOT), pipe.params_hash(st)) == "current"
    assert "--provenance results/provenance/train_bcz.json" in pipe.command(st)


def test_the_header_says_stale():
    from onis.report.tables import provenance_line

    ok = {"jobs": 3, "current": 3, "commits": ["0123456789abcdef"], "stale_code": [], "stale_params": [], "missing": []}
    assert "STALE" not in provenance_line(ok) and "`0123456789`" in provenance_line(ok)
    bad = {**ok, "current": 2, "stale_code": ["train_bcz"]}
    assert "STALE" in provenance_line(bad) and "train_bcz" in provenance_line(bad)
