"""onis.clip: backbones, prompt learner, clip embeddings, the domain backbone (offline, fast)."""
from __future__ import annotations

import json
import os
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("open_clip")

from conftest import ROOT  # noqa: E402
from onis.clip import backbone as B  # noqa: E402
from onis.clip import domain as D  # noqa: E402
from onis.clip.embed import (clip_embedding, clip_embeddings_all, embed_dataset,  # noqa: E402
                             read_embeddings)
from onis.clip.prompt import PromptLearner  # noqa: E402

MAIN = ["slide puck", "close drawer", "push button", "open door"]


@pytest.fixture(autouse=True)
def _offline(monkeypatch):
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")


@pytest.fixture(scope="module")
def rnd():
    return B.load_backbone("random")


# --------------------------------------------------------------------------- prompt learner
def test_prompt_with_plain_token_embeddings_reproduces_encode_text(rnd):
    ref = rnd.model.encode_text(rnd.tokenize(["a photo of a slide puck", "a photo of a open door"]),
                                normalize=True)
    pl = PromptLearner(rnd, ["slide puck", "open door"], init="a photo of a")
    assert pl.n_ctx == 4
    with torch.no_grad():
        out = pl()
        out2 = pl.encode_with_prompt(["open door"])
    assert torch.allclose(out, ref, atol=1e-5)
    assert torch.allclose(out2[0], ref[1], atol=1e-5)
    # the same with an explicit context tensor
    tok = rnd.tokenize(["a photo of a"])[0]
    ctx = rnd.model.token_embedding(tok[1:5]).detach()
    pl2 = PromptLearner(rnd, ["slide puck", "open door"], init=ctx)
    with torch.no_grad():
        assert torch.allclose(pl2(), ref, atol=1e-5)
    # plain text features (truncated) == open_clip's encode_text
    assert torch.allclose(rnd.encode_text(["slide puck"]),
                          rnd.model.encode_text(rnd.tokenize(["slide puck"]), normalize=True), atol=1e-5)


def test_prompt_only_context_gets_gradients(rnd):
    pl = PromptLearner(rnd, MAIN, n_ctx=16)
    assert pl.ctx.shape == (16, rnd.text_width)
    z = pl()
    assert z.shape == (4, rnd.embed_dim)
    assert torch.allclose(z.norm(dim=-1), torch.ones(4), atol=1e-5)
    (z @ torch.randn(rnd.embed_dim)).sum().backward()
    assert pl.ctx.grad is not None and pl.ctx.grad.abs().sum() > 0
    assert [n for n, p in pl.named_parameters()] == ["ctx"]
    assert all(p.grad is None and not p.requires_grad for p in rnd.model.parameters())
    assert list(pl.state_dict()) == ["ctx"]


# --------------------------------------------------------------------------- openai loading
def _tiny_checkpoint(tmp_path):
    model, _, name = B.build_model(B.RANDOM_CFG, "onis-test-tiny", seed=7)
    f = tmp_path / "ckpt" / "open_clip_pytorch_model.bin"
    f.parent.mkdir()
    torch.save(model.state_dict(), f)
    return model, name, f


def test_openai_loader_loads_local_checkpoint(tmp_path):
    model, name, f = _tiny_checkpoint(tmp_path)
    with torch.no_grad():
        ref = model.encode_text(B._create(name)[1](["push button"]), normalize=True)
    for path in (f, f.parent):  # a file, or a folder holding one
        bb = B.load_backbone({"name": "openai", "path": str(path), "model": name, "quick_gelu": False})
        assert bb.name == "openai" and bb.resolved_from == "local_path"
        assert bb.weights_sha256 == B.sha256_file(f)
        assert torch.allclose(bb.encode_text(["push button"]), ref, atol=1e-5)
        z = bb.encode_images(np.random.default_rng(0).integers(0, 255, (3, 48, 48, 3), dtype=np.uint8))
        assert z.shape == (3, bb.embed_dim) and z.dtype == np.float32
        assert np.allclose(np.linalg.norm(z, axis=1), 1, atol=1e-3)
    with pytest.raises(RuntimeError, match="sha256"):
        B.load_backbone({"name": "openai", "path": str(f), "model": name, "quick_gelu": False,
                         "weights_sha256": "0" * 64})


def test_openai_offline_without_weights_fails_at_once(tmp_path, monkeypatch):
    monkeypatch.setenv("HF_HOME", str(tmp_path / "hf"))
    monkeypatch.setenv("HF_HUB_CACHE", str(tmp_path / "hf" / "hub"))
    monkeypatch.setattr(B, "LEGACY_OPENAI_CACHE", tmp_path / "nope" / "ViT-B-32.pt")
    monkeypatch.setattr("huggingface_hub.constants.HF_HUB_CACHE", str(tmp_path / "hf" / "hub"))
    t0 = time.time()
    with pytest.raises(B.WeightsUnavailable) as e:
        B.load_backbone("openai")
    assert time.time() - t0 < 2.0
    msg = str(e.value)
    assert "huggingface-cli download timm/vit_base_patch32_clip_224.openai" in msg
    assert "clip.openai_path" in msg and "clip.backbone: domain" in msg
    with pytest.raises(B.WeightsUnavailable, match="clip.openai_path"):
        B.load_backbone({"name": "openai", "path": str(tmp_path / "missing.pt")})
    # auto falls back to the domain backbone, and says why
    dom = tmp_path / "domain.pt"
    import dataclasses

    from onis.config import load_config

    small = dataclasses.replace(load_config(ROOT / "params.yaml", "tiny").clip.domain, vision_arch="vit",
                                embed_dim=32, image_size=32, vision_layers=1, vision_width=64, patch_size=8,
                                text_width=64, text_layers=1)
    cfg = D.domain_model_config(small)
    model, _, name = B.build_model(cfg, "onis-domain", seed=0)
    D.save_domain_checkpoint(str(dom), model, cfg, name)
    rec = B.resolve_backbone("auto", domain_path=str(dom))
    assert rec["name"] == "domain" and "openai weights unavailable" in rec["resolved_from"]
    assert rec["weights_sha256"] == B.sha256_file(dom) and rec["embed_dim"] == 32 and rec["image_size"] == 32
    p = tmp_path / "backbone.json"
    p.write_text(json.dumps(rec))
    bb = B.load_backbone(str(p))
    assert bb.name == "domain" and "NOT the paper's" in B.record_label(str(p))
    rec["weights_sha256"] = "f" * 64
    p.write_text(json.dumps(rec))
    with pytest.raises(RuntimeError, match="sha256"):
        B.load_backbone(str(p))


# --------------------------------------------------------------------------- Phi_V
def test_clip_embedding_is_normalised_mean_of_window():
    rng = np.random.default_rng(0)
    T, stride, H = 47, 5, 30
    fi = np.arange(0, T, stride, dtype=np.int32)
    e = rng.normal(size=(len(fi), 8)).astype(np.float32)
    e /= np.linalg.norm(e, axis=1, keepdims=True)
    allz = clip_embeddings_all(e.astype(np.float16), fi, T, H)
    assert allz.shape == (T, 8) and allz.dtype == np.float32
    for t in range(T):
        sel = (fi >= t) & (fi < t + H)
        want = e[sel].mean(0) if sel.any() else e[fi <= t][-1]
        want = want / np.linalg.norm(want)
        assert np.allclose(clip_embedding(e, fi, t, H), want, atol=1e-6)
        assert np.allclose(allz[t], want, atol=2e-3)  # float16 input
    assert np.allclose(clip_embedding(e, fi, 0, H), (lambda v: v / np.linalg.norm(v))(e[:6].mean(0)), atol=1e-6)
    assert np.allclose(clip_embedding(e, fi, 46, H), e[-1], atol=1e-6)  # past the last frame (45)


def test_embed_dataset_roundtrip(tmp_path, rnd):
    src = tmp_path / "d.h5"
    rng = np.random.default_rng(1)
    with h5py.File(src, "w") as f:
        f.attrs["kind"] = "train"
        f.attrs["config_id"] = 3
        g = f.create_group("data")
        for i, T in enumerate((12, 7)):
            d = g.create_group(f"demo_{i}")
            d.attrs["num_samples"] = T
            fi = np.arange(0, T, 4, dtype=np.int32)
            d.create_dataset("frame_index", data=fi)
            d.create_dataset("obs/frames", data=rng.integers(0, 255, (len(fi), 16, 16, 3), dtype=np.uint8))
    out = tmp_path / "emb.h5"
    st = embed_dataset(rnd, str(src), str(out), progress=False)
    assert st["episodes"] == 2 and st["frames"] == 3 + 2
    with h5py.File(out, "r") as f:
        assert f.attrs["backbone"] == "random" and f.attrs["weights_sha256"] == rnd.weights_sha256
        assert f["data/demo_0/frame_emb"].dtype == np.float16
    got = list(read_embeddings(str(out)))
    assert [g[0] for g in got] == ["demo_0", "demo_1"] and got[0][3] == 12
    assert got[0][1].shape == (3, rnd.embed_dim) and list(got[0][2]) == [0, 4, 8]
    assert np.allclose(np.linalg.norm(got[1][1], axis=1), 1, atol=2e-3)


# --------------------------------------------------------------------------- domain backbone
def test_caption_grammar_excludes_heldout_variants():
    from onis.data.instructions import REPHRASINGS, heldout_phrases, training_instructions

    train = {t.lower() for t in training_instructions()}
    held = heldout_phrases()
    for s in D.GRAMMAR:
        caps = D.captions(s)
        assert len(caps) >= 20, s
        banned = D.banned_words(s)
        for table in REPHRASINGS.values():  # e.g. no "press" for the button, no "shut" for the drawer
            if s in table:
                assert set(table[s].split()) - set(s.split()) - D.FUNCTION_WORDS <= banned
        for c in caps:
            assert c not in train, c
            padded = f" {c} "
            for h in held:
                assert f" {h} " not in padded, (c, h)
                assert not D._contains_seq(D._content(c), D._content(h)), (c, h)
            assert not set(D.words(c)) & banned, c
    assert "slide puck" not in D.captions("slide puck")


def test_corpus_seeds_are_not_dataset_seeds():
    from onis.config import load_config
    from onis.data.generate import derive_seed
    from onis.envs import EVAL_TASK_IDS, TRAIN_TASK_IDS

    cfg = load_config("params.yaml", "quick")
    specs = D.corpus_specs(cfg)
    assert len(specs) == 4 * cfg.get("clip.domain.clips_per_subtask")
    seeds = {s["seed"] for s in specs}
    ds = {derive_seed(0, k, c, t, e) for k in ("train", "annotated", "eval_demos") for c in range(-1, 13)
          for t in list(TRAIN_TASK_IDS) + list(EVAL_TASK_IDS) for e in range(-1, 30)}
    assert not seeds & ds
    held = [s for s in specs if s["split"] == "heldout"]
    assert 0 < len(held) < len(specs) and all(s["subtask"] not in s["prefix"] for s in specs)


def _fake_corpus(path, n_clips=6, F=6, S=32):
    """Clips whose frames encode their subtask (a coloured square at a subtask-specific place)."""
    rng = np.random.default_rng(0)
    with h5py.File(path, "w") as f:
        f.attrs["subtasks"] = json.dumps(MAIN)
        g = f.create_group("clips")
        j = 0
        for si in range(4):
            for i in range(n_clips):
                fr = rng.integers(0, 40, (F, S, S, 3), dtype=np.uint8)
                y, x = divmod(si, 2)
                fr[:, y * 16:y * 16 + 16, x * 16:x * 16 + 16, si % 3] = 230
                c = g.create_group(f"clip_{j:05d}")
                c.attrs.update({"subtask": MAIN[si], "subtask_index": si, "split": "heldout" if i == 0 else "train",
                                "num_samples": F * 3})
                c.create_dataset("frames", data=fr)
                c.create_dataset("frame_index", data=np.arange(0, 3 * F, 3, dtype=np.int32))
                j += 1


def test_tiny_domain_training_loss_falls(tmp_path):
    corpus = tmp_path / "corpus.h5"
    _fake_corpus(corpus)
    from onis.config import load_config

    small = {"seed": 0, "vision_arch": "vit", "image_size": 32, "patch_size": 8, "vision_width": 64,
             "vision_layers": 1, "text_width": 64, "text_layers": 1, "embed_dim": 32, "epochs": 15, "batch_size": 40,
             "lr": 2e-3, "weight_decay": 0.0, "warmup_steps": 2}
    cfg = load_config(ROOT / "params.yaml", "tiny", overrides={**{f"clip.domain.{k}": v for k, v in small.items()},
                                                               "skills.s_onis.clip_frames": 30})
    out, met = tmp_path / "domain.pt", tmp_path / "m.json"
    m = D.train_domain_clip(cfg, str(corpus), str(out), str(met), progress=False)
    assert m["training"]["loss_last"] < m["training"]["loss_first"] - 0.1
    assert json.loads(met.read_text())["corpus"]["heldout_frames"] == 4 * 6
    assert 0.0 <= m["zero_shot_heldout_frame_accuracy"] <= 1.0
    bb = B.load_backbone({"name": "domain", "path": str(out)})
    assert bb.image_size == 32 and bb.embed_dim == 32


def _train_prefixes(max_len=None):
    from onis.envs import TASKS, TRAIN_TASK_IDS

    return {tuple(TASKS[i][:k]) for i in TRAIN_TASK_IDS for k in range(0, len(TASKS[i]) + 1)
            if max_len is None or k <= max_len}


def test_corpus_follows_train_task_prefixes_only():
    """no corpus clip follows an eval-task order beyond the prefixes train tasks share."""
    from onis.config import load_config
    from onis.envs import TASKS

    allowed = _train_prefixes()
    for profile in ("quick", "tiny", "paper"):
        cfg = load_config("params.yaml", profile)
        specs = D.corpus_specs(cfg)
        for s in specs:
            run = tuple(s["prefix"]) + (s["subtask"],)
            assert run in allowed, (profile, run)
            assert tuple(TASKS[s["task_id"]][:len(run)]) == run
        # every prefix length the train tasks offer is drawn for some clip (diverse scene states)
        if profile == "quick":
            assert {len(s["prefix"]) for s in specs} == set(range(int(cfg.get("clip.domain.max_prefix")) + 1))
            assert len({tuple(s["prefix"]) + (s["subtask"],) for s in specs}) >= 30


def test_corpus_check_bites_on_an_eval_prefix():
    """The membership test above can fail: an eval task's full order is no train prefix."""
    from onis.envs import EVAL_TASK_IDS, TASKS

    allowed = _train_prefixes()
    assert all(tuple(TASKS[i]) not in allowed for i in EVAL_TASK_IDS)
    assert all(tuple(TASKS[i][:3]) not in allowed for i in EVAL_TASK_IDS)


def test_registered_model_configs_leave_no_folder_behind(tmp_path):
    """register_model_config writes open_clip configs into a temporary folder: gone at exit."""
    import subprocess
    import sys

    code = ("from onis.clip import backbone as b; b.register_model_config('onis-test-cfg', {'embed_dim': 8}); "
            "print(b._CONFIG_DIR)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    d = Path(out.stdout.strip().splitlines()[-1])
    assert d.name.startswith("onis-open-clip-configs-") and not d.exists()
