"""The real-world stand-in (``tbl: realworld_noisy_finetune``): a shifted render domain
changes pixels and never physics; a recorded episode replays to its recorded states and frames;
the ``shift_*`` variants copy only the deployment stages; the fine-tuned prompt recognises skills
while pi_tr keeps the embeddings it knows; the report puts each artifact in its cell."""
from __future__ import annotations

import dataclasses
import json

import h5py
import numpy as np
import pytest

from conftest import ROOT
from onis.config import load_config
from onis.constants import LEVELS
from onis.pipeline import Pipeline
from onis.variants import REALWORLD_EVALS, VARIANTS

PARAMS = str(ROOT / "params.yaml")
SHIFTED = [v for v in VARIANTS if v.table == "realworld_noisy_finetune"]


@pytest.fixture(scope="module")
def cfg():
    return load_config(PARAMS, profile="tiny")


def _shift(cfg):
    from onis.envs.visual_shift import VisualShift

    return VisualShift.from_cfg(dataclasses.replace(cfg.domain_shift, kind="shifted"))


# --------------------------------------------------------------------------- the render domain
def test_the_shift_changes_pixels_and_never_states(cfg):
    from onis.envs import MultiStageMetaWorld

    rng = np.random.default_rng(0)
    acts = rng.uniform(-1, 1, (25, 4)).astype(np.float32)
    runs = []
    for shift in (None, _shift(cfg)):
        env = MultiStageMetaWorld(subtasks=("slide puck",), render_size=64, visual_shift=shift)
        obs, _ = env.reset(seed=7)
        states, frames = [obs], [env.render()]
        for a in acts:
            obs, *_ = env.step(a)
            states.append(obs)
        frames.append(env.render())
        runs.append((np.array(states), np.array(frames), env.model))
        env.close()
    (s0, f0, m0), (s1, f1, m1) = runs
    assert np.array_equal(s0, s1)                                  # bit-identical physics
    assert np.abs(f0.astype(int) - f1.astype(int)).mean() > 10     # another picture
    for field in ("body_pos", "body_mass", "geom_size", "geom_friction", "jnt_range", "actuator_gear"):
        assert np.array_equal(getattr(m0, field), getattr(m1, field)), field
    assert not np.array_equal(m0.geom_rgba, m1.geom_rgba) and not np.array_equal(m0.cam_pos, m1.cam_pos)


def test_the_shift_is_off_by_default(cfg):
    from onis.envs.visual_shift import VisualShift

    assert cfg.domain_shift.kind == "none" and VisualShift.from_cfg(cfg.domain_shift) is None


@pytest.fixture(scope="module")
def recorded(cfg, tmp_path_factory):
    """One recorded K = 1 expert episode in a dataset-like HDF5 group."""
    import onis.envs as api
    from onis.data.generate import make_env, run_episode
    import zlib

    env = make_env(api, cfg, ("close drawer",), api.DynamicsParams(m=0.1, b=0.0, l=0.1), 5)
    rec = run_episode(env, api.Expert, 11, 5)
    env.close()
    path = tmp_path_factory.mktemp("replay") / "d.h5"
    with h5py.File(path, "w") as f:
        g = f.create_group("data").create_group("demo_0")
        g.attrs.update({"subtasks": json.dumps(["close drawer"]), "seed": 11, "m": 0.1, "b": 0.0, "l": 0.1})
        g["states"], g["actions"], g["frame_index"] = rec.states, rec.actions, rec.frame_index
        S = rec.frame_size                                       # chunks: zlib streams of one frame each
        g["obs/frames"] = np.stack([np.frombuffer(zlib.decompress(c), np.uint8).reshape(S, S, 3)
                                    for c in rec.frame_chunks])
    return path


def test_a_replay_visits_the_recorded_states_and_frames(cfg, recorded, tmp_path):
    import shutil

    from onis.data.replay import ReplayError, replay_frames

    with h5py.File(recorded, "r") as f:
        g = f["data/demo_0"]
        stored = g["obs/frames"][()]
        assert np.array_equal(replay_frames(cfg, g), stored)      # the recording's own domain: the same bytes
        shifted = replay_frames(cfg, g, _shift(cfg))
        assert shifted.shape == stored.shape and not np.array_equal(shifted, stored)
    other = shutil.copy(recorded, tmp_path / "other.h5")          # (the module's recording stays intact)
    with h5py.File(other, "a") as f:                               # another recording: refused, not rendered
        f["data/demo_0/states"][3, 0] += 0.01
    with h5py.File(other, "r") as f, pytest.raises(ReplayError, match="step 3"):
        replay_frames(cfg, f["data/demo_0"], _shift(cfg))


def test_the_deployment_frames_are_the_shifted_replay_then_the_noise(cfg, recorded):
    from onis.clip.embed import deployment_frames
    from onis.clip.noise import corrupt_frames
    from onis.data.replay import replay_frames

    noise = dataclasses.replace(load_config(PARAMS, profile="tiny").video_noise, kind="cutout")
    with h5py.File(recorded, "r") as f:
        g = f["data/demo_0"]
        assert np.array_equal(deployment_frames(g, "demo_0"), g["obs/frames"][()])      # the main run: as recorded
        shifted = replay_frames(cfg, g, _shift(cfg))
        assert np.array_equal(deployment_frames(g, "demo_0", _shift(cfg), None, cfg), shifted)
        assert np.array_equal(deployment_frames(g, "demo_0", _shift(cfg), noise, cfg),
                              corrupt_frames(shifted, noise, "demo_0"))


def test_combined_noise_applies_every_corruption(cfg):
    from onis.clip.noise import corrupt_frames

    p = load_config(PARAMS, profile="quick").video_noise
    frames = np.full((6, 112, 112, 3), 200, np.uint8)
    out = corrupt_frames(frames, dataclasses.replace(p, kind="combined"), "demo_0")
    erased = (out == 0).all(-1).sum(axis=(1, 2))
    assert (erased >= 4).all() and (erased <= 16 * 4).all()       # cutout: 2 x 2 px squares at 112 px
    kept = out[(out != 0).all(-1)].astype(float)
    assert kept.std() > 1.0                                        # Gaussian noise on the rest ...
    means = [f[(f != 0).all(-1)].mean() for f in out]
    assert np.ptp(means) > 1.0                                     # ... and a colour jitter per frame


# --------------------------------------------------------------------------- the variants
@pytest.mark.parametrize("v", SHIFTED, ids=lambda v: v.name)
def test_a_shift_variant_copies_only_the_deployment_stages(v):
    pipe = Pipeline.from_params(PARAMS, profile="tiny", params_arg="params.yaml")
    copies = {s.name.split("__")[0] for s in pipe.stages if s.variant == v.name}
    assert copies == {"embed_eval_demos", "finetune_prompt", *REALWORLD_EVALS}   # nothing is retrained
    emb, ft = pipe.stage(f"embed_eval_demos__{v.name}"), pipe.stage(f"finetune_prompt__{v.name}")
    assert "--deployment-domain" in pipe.command(emb) and "domain_shift.kind=shifted" in pipe.command(emb)
    for st in (emb, ft):
        assert pipe.params_hash(st) != pipe.params_hash(pipe.stage(st.name.split("__")[0]))
    assert ft.inputs["s_onis"] == "results/skills/s_onis.pt"      # tuned from the main run's prompt
    ev = pipe.stage(f"evaluate_s_onis_video_finetuned__{v.name}")
    assert ev.inputs["s_onis"] == ft.outs[0].path and ev.inputs["emb"] == emb.outs[0].path
    assert "evaluation.levels=" in pipe.command(ev)
    results = [o.path for t in REALWORLD_EVALS for o in pipe.stage(f"{t}__{v.name}").outs]
    assert set(results) <= set(pipe.stage("report").inputs["ablations"])


def test_only_the_eval_demos_embedding_renders_in_the_shifted_domain():
    pipe = Pipeline.from_params(PARAMS, profile="quick", params_arg="params.yaml")
    readers = {s.name.split("__")[0] for s in pipe.stages if any(p == "domain_shift.kind" or p == "domain_shift"
                                                                 for p in s.params)}
    assert readers == {"embed_eval_demos", "finetune_prompt"}


# --------------------------------------------------------------------------- the fine-tuned encoder
def test_a_finetuned_prompt_recognises_skills_but_hands_pi_tr_the_trained_ones():
    from onis.skills.s_onis import SOnIS

    z_L = np.eye(3, dtype=np.float32)
    z_match = np.roll(z_L, 1, axis=0)                             # recognises skill i where z_L sees i - 1
    plain = SOnIS(z_L=z_L, skill_names=["a", "b", "c"], instructions=["a", "b", "c"], H=4)
    tuned = dataclasses.replace(plain, z_match=z_match)
    phi = np.eye(3, dtype=np.float32)
    assert plain.scores(phi).argmax(1).tolist() == [0, 1, 2]
    assert tuned.scores(phi).argmax(1).tolist() == [1, 2, 0]
    assert np.array_equal(tuned.embedding([1, 2]), z_L[[1, 2]]) and tuned.finetuned and not plain.finetuned


# --------------------------------------------------------------------------- the report
def _results(path, method, score, match):
    eps = [{"K": K, "level": lv, "episode": i, "task_id": 16 + i % 3, "seed": 100 * K + i, "score": float(score(K, i)),
            "skill_match": float(match(K, i)), "success": False, "completed": 0, "m": 0.0, "b": 0.0, "steps": 10}
           for K in (1, 4) for lv in LEVELS for i in range(4)]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"method": method, "modality": "video", "specs": "oneshot", "episodes": eps,
                                "summary": []}))
    return str(path)


def test_the_standin_tables_pair_each_row_with_the_main_run(tmp_path, monkeypatch):
    from onis.report.use_cases import write_use_cases

    monkeypatch.chdir(tmp_path)
    main = [_results(tmp_path / "results/eval/onis_s_onis_video.json", "S-OnIS", lambda K, i: 1.0, lambda K, i: 1.0),
            _results(tmp_path / "results/eval/onis_s_onis_video_finetuned.json", "S-OnIS w/ fine-tune",
                     lambda K, i: 1.0, lambda K, i: 1.0)]
    root = tmp_path / "results/variants/shift_noisy/eval"
    var = [_results(root / "onis_s_onis_video.json", "S-OnIS", lambda K, i: float(i % 2), lambda K, i: 0.5),
           _results(root / "onis_s_onis_video_finetuned.json", "S-OnIS w/ fine-tune", lambda K, i: 1.0,
                    lambda K, i: 0.75)]
    main, var = ([p.replace(str(tmp_path) + "/", "") for p in ps] for ps in (main, var))
    text, metrics, figs = write_use_cases(main, var, VARIANTS, str(tmp_path / "figs"))
    noisy = metrics["shift_noisy"]
    assert noisy["table"] == "realworld_noisy_finetune" and noisy["label"] == "Shifted, noisy"
    assert noisy["cells"]["S-OnIS"]["percent"] == 50.0 and noisy["cells"]["S-OnIS"]["episodes"] == 8  # stationary only
    assert noisy["cells"]["S-OnIS w/ fine-tune"]["percent"] == 100.0
    assert noisy["paired_difference"]["S-OnIS"]["mean"] == -50.0
    assert noisy["skill_match"]["cells"]["S-OnIS"]["percent"] == 50.0
    assert noisy["skill_match"]["cells"]["S-OnIS w/ fine-tune"]["percent"] == 75.0
    assert metrics["main"]["realworld_noisy_finetune"]["cells"]["S-OnIS"]["percent"] == 100.0
    assert metrics["main"]["realworld_noisy_finetune"]["skill_match"]["cells"]["S-OnIS"]["percent"] == 100.0
    assert "| Shifted, noisy | 50.0 [" in text and "(73.8) |" in text and "(89.2) |" in text
    assert "skills matching ratio" in text and "stand-in" in text.lower()
    assert (tmp_path / "figs/realworld_noisy_finetune.png").stat().st_size > 0
