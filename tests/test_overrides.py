"""`onis ... --set KEY=VALUE` and the training-seed replicates built from the pipeline's jobs."""
from __future__ import annotations

import shlex
import subprocess
import sys

import pytest

from onis.config import ConfigError, load_config, parse_overrides


def test_set_overrides_a_key_and_changes_the_hash():
    base = load_config("params.yaml", "tiny")
    c = load_config("params.yaml", "tiny", overrides=parse_overrides(["skills.seed=7", "skill_transfer.steps=5"]))
    assert c.skills.seed == 7 and c.skill_transfer.steps == 5 and c.hash != base.hash
    assert c.section_hash(["data"]) == base.section_hash(["data"])   # untouched sections keep their hash
    assert parse_overrides(["evaluation.K=[1, 2]"]) == {"evaluation.K": [1, 2]}


@pytest.mark.parametrize("item, pattern", [
    ("skills.sed=1", r"--set skills.sed: unknown key 'sed' under skills \(allowed: .*seed"),
    ("skills.seed=-1", r"skills.seed = -1: must be in"),
    ("skills.s_onis.sequence=smooth", r"skills.s_onis.sequence.*segment"),
    ("noequals", r"expected KEY=VALUE"),
])
def test_bad_overrides_fail_naming_the_key(item, pattern):
    with pytest.raises(ConfigError, match=pattern):
        load_config("params.yaml", "tiny", overrides=parse_overrides([item]))


def test_cli_refuses_a_bad_override_without_a_traceback():
    p = subprocess.run([sys.executable, "-m", "onis", "config", "--profile", "tiny", "--set", "skills.sed=1"],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 2 and "unknown key 'sed'" in p.stderr and "Traceback" not in p.stderr


def test_seed_replicas_move_every_chain_output_and_keep_the_data():
    from onis import pipeline as pl
    from onis import seeds

    pipe = pl.Pipeline.from_params("params.yaml", profile="tiny")
    jobs = seeds.replica_jobs(pipe, 3)
    assert {j.stage for j in jobs} == set(seeds.CHAIN)
    outs = [o for j in jobs for o in j.outs]
    assert len(outs) == len(set(outs)) and all(o.startswith("results/seeds/seed3/") for o in outs)
    main_outs = {o for j in pipe.jobs() if j.stage in seeds.CHAIN for o in j.outs}
    for j in jobs:
        assert not set(j.inputs) & main_outs, (j.stage, j.inputs)      # never the main run's chain outputs
        assert all(t not in main_outs for t in j.cmd)
        sets = [j.cmd[i + 1] for i, t in enumerate(j.cmd) if t == "--set"]
        assert sets == [f"{k}=3" for k in seeds.SEED_KEYS]
        assert "results/seeds/seed3/logs/" in shlex.join(j.cmd)
    emb = next(j for j in jobs if j.stage == "embed_frames")
    assert "results/data/cfg0.h5" in emb.inputs                        # datasets are shared
    clip = next(j for j in jobs if j.stage == "train_domain_clip")
    assert clip.inputs == (pl.DOMAIN_CORPUS_H5,)                       # so is the domain corpus


def test_seed_spread_table(tmp_path):
    import json

    from onis.report.seeds_table import seed_spread_table

    p = tmp_path / "spread.json"
    p.write_text(json.dumps({"runs": ["main", "seed1"], "seed_keys": ["skills.seed"], "cells": [
        {"method": "S-OnIS", "modality": "video", "K": 1, "level": "stationary", "runs": {"main": 0.5, "seed1": 0.75},
         "min": 0.5, "max": 0.75, "range": 0.25}]}))
    t = seed_spread_table(str(p))
    assert "| S-OnIS | video | 1 | stationary | 50.0 | 75.0 | 25.0 |" in t and "largest 25.0 points" in t
    assert seed_spread_table(str(tmp_path / "none.json")) == ""
