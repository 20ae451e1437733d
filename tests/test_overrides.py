"""`onis ... --set KEY=VALUE` and the seed-spread table (the variants: tests/test_variants.py)."""
from __future__ import annotations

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


def test_seed_spread_table(tmp_path):
    import json

    from onis.report.seeds_table import seed_spread_table

    p = tmp_path / "spread.json"
    p.write_text(json.dumps({"runs": ["main", "seed1"], "seed_keys": ["skills.seed"], "cells": [
        {"method": "S-OnIS", "modality": "video", "K": 1, "level": "stationary", "runs": {"main": 0.5, "seed1": 0.75},
         "min": 0.5, "max": 0.75, "range": 0.25}]}))
    t = seed_spread_table(str(p))
    assert "| S-OnIS | video | 1 | stationary | 50.0 | 75.0 | 62.5 | 25.0 |" in t and "largest 25.0 points" in t
    assert "highest of the runs in 0 of 1 cells" in t
    assert seed_spread_table(str(tmp_path / "none.json")) == ""


def test_seed_spread_keeps_the_episode_sets_apart(tmp_path):
    """Tables 1/2's stationary K = 1 cell and table:language_stationary's share method, modality, K
    and level: the spread keeps them apart by the results' ``specs``."""
    import json

    from onis.report.seeds_table import spread

    paths = []
    for specs, score in (("oneshot", 1.0), ("unseen_stationary", 0.25)):
        p = tmp_path / f"{specs}.json"
        p.write_text(json.dumps({"method": "S-OnIS", "modality": "language", "specs": specs,
                                 "summary": [{"K": 1, "level": "stationary", "score": score}]}))
        paths.append(str(p))
    cells = spread({"main": paths})["cells"]
    assert sorted((c["specs"], c["runs"]["main"]) for c in cells) == [("oneshot", 1.0), ("unseen_stationary", 0.25)]
