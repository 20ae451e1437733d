"""params.yaml loading, profiles and validation (onis/config.py)."""

from __future__ import annotations

import copy

import pytest
import yaml

from conftest import ROOT
from onis import params
from onis.constants import SCENE_SUBTASKS
from onis.config import ConfigError, config_hash, load_config, read_params, resolve

RAW = read_params(ROOT / "params.yaml")


def raw(**edits):
    r = copy.deepcopy(RAW)
    for dotted, value in edits.items():
        d = r
        parts = dotted.split("__")
        for p in parts[:-1]:
            d = d.setdefault(p, {})
        if value is _DELETE:
            del d[parts[-1]]
        else:
            d[parts[-1]] = value
    return r


_DELETE = object()


def test_committed_params_valid_for_every_profile():
    for name in ("tiny", "quick", "paper"):
        cfg = resolve(RAW, profile=name)
        assert cfg.profile == name
        assert len(cfg.dynamics.train_m) == 13
        assert cfg.dynamics.levels.low == [1.0, 1.3333]
    assert resolve(RAW).profile == RAW["profile"] == "quick"


def test_paper_profile_is_the_papers_scale():
    cfg = resolve(RAW, profile="paper")
    assert cfg.data.episodes_per_task == 15 and len(cfg.data.config_ids) == 13
    assert 16 * cfg.data.episodes_per_task * len(cfg.data.config_ids) == 3120
    assert cfg.skills.s_onis.batch_size == 1024 and cfg.baselines.dt.batch_size == 64
    assert cfg.skills.s_onis.clip_frames == 30 and cfg.dynamics_encoder.subtraj_len == 3
    assert cfg.skills.u_onis.subtraj_len == 20 and cfg.skills.s_onis.contrastive_alpha == 1.0
    assert (cfg.skills.s_onis.prompt_tokens, cfg.skills.s_onis.prompt_dim) == (16, 512)
    assert cfg.dynamics_encoder.lr == 5.55e-4 and cfg.skills.u_onis.lr == 5e-5


def test_profile_overrides_merge():
    tiny = resolve(RAW, profile="tiny")
    assert tiny.data.config_ids == [0, 6, 12]
    assert tiny.data.render_size == 64 and tiny.data.seed == 0  # merged, not replaced
    assert tiny.skills.s_onis.batch_size == 64 and tiny.skills.s_onis.prompt_dim == 512
    quick = resolve(RAW, profile="quick")
    assert quick.data.episodes_per_task == 2 and quick.data.render_size == 112


def test_access_styles_and_hash():
    cfg = resolve(RAW, profile="tiny")
    assert cfg.data.render_size == cfg.get("data.render_size") == 64
    assert isinstance(cfg.data, params.Data) and isinstance(cfg.dynamics_encoder.decoder, params.MLP)
    assert cfg.get("dynamics_encoder.decoder") == cfg.dynamics_encoder.decoder.to_dict()
    assert cfg.get("data.nope", None) is None
    with pytest.raises(AttributeError, match="nope"):
        cfg.data.nope
    with pytest.raises(AttributeError):
        cfg.data = 1
    with pytest.raises(AttributeError):   # the sections are frozen
        cfg.data.seed = 1
    assert cfg.hash == resolve(copy.deepcopy(RAW), profile="tiny").hash  # stable
    assert cfg.hash != resolve(RAW, profile="quick").hash
    assert cfg.hash == config_hash(cfg.to_dict())
    assert cfg.flat()["data.config_ids"] == "[0, 6, 12]"
    assert cfg.section_hash(["data"]) != cfg.section_hash(["env"])


def test_profile_precedence(monkeypatch, tmp_path):
    p = tmp_path / "params.yaml"
    p.write_text(yaml.safe_dump(RAW))
    assert load_config(p).profile == "quick"
    monkeypatch.setenv("ONIS_PROFILE", "tiny")
    assert load_config(p).profile == "tiny"
    assert load_config(p, profile="paper").profile == "paper"


@pytest.mark.parametrize("edits, profile, pattern", [
    # wrong types
    ({"data__render_size": "big"}, None, r"data\.render_size = 'big': must be an integer"),
    ({"data__episodes_per_task": 1.5}, "paper", r"data\.episodes_per_task = 1\.5: must be an integer"),
    ({"env__w_scale": "x"}, None, r"env\.w_scale = 'x': must be a number"),
    ({"data__config_ids": 3}, "paper", r"data\.config_ids = 3: must be a list"),
    ({"env__subtasks": [1]}, None, r"env\.subtasks\[0\] = 1: must be a string"),
    ({"data__seed": True}, None, r"data\.seed = True: must be an integer"),
    # bad choices / enum values
    ({"profiles__tiny__data__render_size": 50}, "tiny", r"data\.render_size = 50: must be one of \[64, 96, 112, 128, 224\]"),
    ({"env__camera": "fisheye"}, None, r"env\.camera = 'fisheye': must be one of \['scene'"),
    ({"evaluation__levels": ["stationary", "extreme"]}, None, r"evaluation\.levels\[1\] = 'extreme': must be one of"),
    ({"skills__decoder__activation": "swish"}, None, r"skills\.decoder\.activation = 'swish': must be one of"),
    # out of range
    ({"baselines__dt__dropout": 1.5}, None, r"baselines\.dt\.dropout = 1\.5: must be in \[0\.0, 0\.99\]"),
    ({"skill_transfer__lr": 0.0}, None, r"skill_transfer\.lr = 0\.0: must be in \(0\.0, 1\.0\]"),
    ({"data__episodes_per_task": 0}, "paper", r"data\.episodes_per_task = 0: must be in \[1, 1000\]"),
    ({"data__config_ids": [0, 13]}, "paper", r"data\.config_ids\[1\] = 13: must be in \[0, 12\]"),
    ({"data__config_ids": [1, 1]}, "paper", r"data\.config_ids = \[1, 1\]: items must be unique"),
    ({"dynamics__levels__low": [1.4, 1.2]}, None, r"dynamics\.levels\.low = \[1\.4, 1\.2\]: must be \[low, high\]"),
    ({"dynamics__eval_m": [0.1]}, None, r"dynamics\.eval_m = \[0\.1\]: must have exactly 2 items"),
    # unknown / missing keys
    ({"data__foo": 1}, None, r"unknown key 'data\.foo' \(allowed: annotated_episodes, config_ids"),
    ({"profiles__tiny__data__foo": 1}, None, r"unknown key 'profiles\.tiny\.data\.foo'"),
    ({"profiles__quick__skils": {}}, None, r"unknown key 'profiles\.quick\.skils' \(allowed:"),
    ({"nonsense": 1}, None, r"unknown key 'nonsense' \(allowed:"),
    ({"data__seed": _DELETE}, None, r"missing key 'data\.seed'"),
    ({"profiles__paper": _DELETE}, None, r"missing key 'profiles\.paper'"),
    # bad profile names
    ({"profile": "huge"}, None, r"profile = 'huge': must be one of \['tiny', 'quick', 'paper'\]"),
])
def test_invalid_params_name_the_key(edits, profile, pattern):
    with pytest.raises(ConfigError, match=pattern) as e:
        resolve(raw(**edits), profile=profile, path="params.yaml")
    assert str(e.value).startswith("params.yaml")


def test_bad_profile_argument_and_env(monkeypatch):
    with pytest.raises(ConfigError, match=r"--profile = 'nope': must be one of \['tiny', 'quick', 'paper'\]"):
        resolve(RAW, profile="nope")
    monkeypatch.setenv("ONIS_PROFILE", "nope")
    with pytest.raises(ConfigError, match=r"ONIS_PROFILE = 'nope'"):
        resolve(RAW)


def test_profile_error_mentions_profile():
    # an override is checked where it is written ...
    with pytest.raises(ConfigError, match=r"params\.yaml: profiles\.tiny\.data\.frame_stride = 0: must be in"):
        resolve(raw(profiles__tiny__data__frame_stride=0), profile="tiny", path="params.yaml")
    # ... the merged result per profile, each profile even when another one is chosen
    with pytest.raises(ConfigError, match=r"params\.yaml \(profile tiny\): data\.config_ids\[2\] = 12: must be in \[0, 9\]"):
        resolve(raw(dynamics__train_m=[0.1 * i for i in range(10)], profiles__quick__data__config_ids=[0]),
                profile="quick", path="params.yaml")


def test_optional_key_task_ids():
    assert resolve(RAW).data.task_ids is None
    cfg = resolve(raw(profiles__tiny__data__task_ids=[0, 2]), profile="tiny")
    assert cfg.data.task_ids == [0, 2]
    with pytest.raises(ConfigError, match=r"data\.task_ids\[0\] = 1: must be a train task of the scene standard: "
                                          r"one of \[0, 2, 3,"):
        resolve(raw(profiles__tiny__data__task_ids=[1]), profile="tiny")   # an eval task
    with pytest.raises(ConfigError, match=r"data\.task_ids\[0\] = 3: must be a train task of the scene long_horizon"):
        resolve(raw(env__scene="long_horizon", env__subtasks=list(SCENE_SUBTASKS["long_horizon"]),
                    profiles__tiny__data__task_ids=[3]), profile="tiny")
    with pytest.raises(ConfigError, match=r"env\.subtasks = .*: scene long_horizon has the subtasks"):
        resolve(raw(env__scene="long_horizon"), profile="tiny")   # the 4 standard subtasks
    cfg = resolve(raw(env__scene="long_horizon", env__subtasks=list(SCENE_SUBTASKS["long_horizon"]),
                      profiles__tiny__data__task_ids=[100, 115]), profile="tiny")
    assert cfg.data.task_ids == [100, 115]


def test_bad_files(tmp_path):
    p = tmp_path / "p.yaml"
    p.write_text("a: [1,\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_config(p)
    p.write_text("- 1\n")
    with pytest.raises(ConfigError, match="mapping at the top level"):
        load_config(p)
    with pytest.raises(ConfigError, match="no such parameter file"):
        load_config(tmp_path / "missing.yaml")


def test_cli_rejects_bad_params(tmp_path, capsys):
    from onis.cli import main

    p = tmp_path / "params.yaml"
    p.write_text(yaml.safe_dump(raw(data__render_size=50)))
    rc = main(["generate-annotated", "--params", str(p), "--profile", "paper", "--out", str(tmp_path / "x.h5")])
    assert rc == 2
    assert "data.render_size = 50: must be one of [64, 96, 112, 128, 224]" in capsys.readouterr().err
    assert not (tmp_path / "x.h5").exists()


def _keys(d, prefix=""):
    return {k2 for k, v in d.items() for k2 in (_keys(v, f"{prefix}{k}.") if isinstance(v, dict) else [f"{prefix}{k}"])}


def _fields(obj, prefix=""):
    import dataclasses

    out = set()
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        out |= _fields(v, f"{prefix}{f.name}.") if dataclasses.is_dataclass(v) else {f"{prefix}{f.name}"}
    return out


def test_typed_sections_are_named_as_the_params_keys():
    """Every key of params.yaml is a field of its typed section under the same name, and
    nothing else is (no renaming on the way from the file to the code)."""
    cfg = resolve(RAW, profile="quick")
    file_keys = _keys({k: v for k, v in RAW.items() if k != "profiles"})
    optional = {"data.task_ids", "clip.openai_path", "skills.s_onis.annotations", "env.scene",
                "skills.s_onis.label_in_order", "skills.s_onis.label_boundaries"}   # optional keys params.yaml leaves out
    assert _fields(cfg._params) - optional == file_keys
    assert set(params.SCHEMA.fields) == {f.name for f in __import__("dataclasses").fields(params.OnisParams)}


@pytest.mark.parametrize("edits, pattern", [
    ({"skills__u_onis__d_model": 66}, r"skills\.u_onis\.d_model = 66: must be a multiple of n_heads = 4"),
    ({"baselines__dt__embed_dim": 130}, r"baselines\.dt\.embed_dim = 130: must be a multiple of n_heads = 4"),
    ({"profiles__quick__clip__domain__text_width": 100},
     r"clip\.domain\.text_width = 100: must be a multiple of 64"),
    ({"evaluation__u_onis_codes": "online"},   # a code held until a reward needs Phi_dec to end it at deployment
     r"evaluation\.u_onis_codes = 'online': must be held where skills\.u_onis\.hold is reward"),
])
def test_cross_field_checks_live_in_the_sections(edits, pattern):
    with pytest.raises(ConfigError, match=pattern):
        resolve(raw(**edits), profile="quick")
    # the same check runs when a section is built directly
    import dataclasses

    sec = resolve(RAW, profile="quick").skills.u_onis
    with pytest.raises(ConfigError, match="d_model"):
        dataclasses.replace(sec, d_model=66)
