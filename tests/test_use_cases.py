"""Use cases: noisyvisual -- each corruption changes frames as the paper's appendix
specifies and is seeded, the noisy variants reach exactly the eval demos' embedding and the
video evaluations; novellanguage -- the rephrased instructions reach only the language
evaluations; the report puts each artifact in its cell, paired with the clean run."""
from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
import torch
from scipy import ndimage

from conftest import ROOT
from onis.clip.noise import corrupt_frames, cutout_side
from onis.config import load_config
from onis.constants import LEVELS
from onis.pipeline import Pipeline
from onis.variants import ABLATION_TABLES, NOISY_VIDEO_EVALS, NOVEL_LANGUAGE_EVALS, VARIANTS

PARAMS = str(ROOT / "params.yaml")
NOISY = [v for v in VARIANTS if v.table == "noisyvisual"]
REPHRASED = [v for v in VARIANTS if v.table == "novellanguage"]


@pytest.fixture(scope="module")
def noise():
    return load_config(PARAMS, profile="quick").video_noise


def _kind(p, kind, **kw):
    return dataclasses.replace(p, kind=kind, **kw)


# --------------------------------------------------------------------------- corruptions
def test_gaussian_noise_has_the_papers_mean_and_a_variance_per_frame(noise):
    clean = np.full((12, 112, 112, 3), 128, np.uint8)
    d = corrupt_frames(clean, _kind(noise, "gaussian_noise"), "demo_0").astype(float) - 128
    assert abs(d.mean() - 1.0) < 0.05                            # mean 1 on 0-255 pixels
    var = d.var(axis=(1, 2, 3))
    assert ((var > 1 - 0.2) & (var < 10 + 0.5)).all()            # v ~ U[1, 10] (+ rounding: 1/12)
    assert var.max() - var.min() > 1.0                           # every frame draws its own variance


def test_color_jitter_draws_per_frame_and_is_the_identity_at_zero(noise):
    frame = np.random.default_rng(0).integers(30, 220, (1, 64, 64, 3), dtype=np.uint8)
    frames = np.repeat(frame, 8, axis=0)
    out = corrupt_frames(frames, _kind(noise, "color_jitter"), "demo_0")
    assert out.shape == frames.shape and out.dtype == np.uint8
    assert not np.array_equal(out, frames)
    assert len({o.tobytes() for o in out}) == len(out)           # a fresh draw for every frame
    ratio = out.reshape(8, -1).mean(1) / frames.reshape(8, -1).mean(1)
    assert ((ratio > 0.8) & (ratio < 1.25)).all()                # +-10% factors: a mild change
    still = corrupt_frames(frames, _kind(noise, "color_jitter", brightness=0.0, contrast=0.0, saturation=0.0,
                                         hue=0.0), "demo_0")
    assert np.array_equal(still, frames)


@pytest.mark.parametrize("size, side", [(224, 4), (112, 2), (64, 1)])
def test_cutout_erases_16_squares_of_the_scaled_side(noise, size, side):
    p = _kind(noise, "cutout")
    assert cutout_side(size, p) == side
    out = corrupt_frames(np.full((16, size, size, 3), 255, np.uint8), p, "demo_0")
    erased = (out == 0).all(-1)
    assert ((out == 0) | (out == 255)).all() and (erased == (out == 0).any(-1)).all()
    counts = erased.sum(axis=(1, 2))
    assert ((counts >= side * side) & (counts <= 16 * side * side)).all()
    assert np.median(counts) == 16 * side * side                 # 16 squares (rarely overlapping)
    for m in erased:                                             # a union of side x side squares
        assert np.array_equal(ndimage.binary_opening(m, np.ones((side, side))), m)
        assert ndimage.label(m)[1] <= 16


def test_corruptions_are_seeded_by_key_and_leave_torch_alone(noise):
    frames = np.random.default_rng(1).integers(0, 255, (4, 32, 32, 3), dtype=np.uint8)
    for kind in ("color_jitter", "gaussian_noise", "cutout"):
        p = _kind(noise, kind)
        torch.manual_seed(5)
        before = torch.random.get_rng_state()
        a = corrupt_frames(frames, p, "demo_3")
        assert torch.equal(torch.random.get_rng_state(), before)
        assert np.array_equal(a, corrupt_frames(frames, p, "demo_3"))
        assert not np.array_equal(a, corrupt_frames(frames, p, "demo_4"))
        assert not np.array_equal(a, corrupt_frames(frames, _kind(noise, kind, seed=noise.seed + 1), "demo_3"))
    assert np.array_equal(corrupt_frames(frames, noise, "demo_3"), frames)          # kind none


def test_a_bad_noise_kind_fails_naming_the_key(tmp_path):
    import yaml

    raw = yaml.safe_load(open(PARAMS))
    raw["video_noise"]["kind"] = "blur"
    bad = tmp_path / "params.yaml"
    bad.write_text(yaml.safe_dump(raw))
    with pytest.raises(Exception, match=r"video_noise\.kind.*(color_jitter|cutout)"):
        load_config(str(bad), profile="tiny")


def test_embedding_a_noisy_dataset_changes_only_its_frames(tmp_path, noise):
    import h5py

    from onis.clip import backbone as B
    from onis.clip.embed import embed_dataset, embedding_info, read_embeddings

    src = tmp_path / "d.h5"
    rng = np.random.default_rng(1)
    with h5py.File(src, "w") as f:
        f.attrs["kind"] = "eval_demos"
        d = f.create_group("data").create_group("demo_0")
        d.attrs["num_samples"] = 12
        d.create_dataset("frame_index", data=np.arange(0, 12, 4, dtype=np.int32))
        d.create_dataset("obs/frames", data=rng.integers(0, 255, (3, 16, 16, 3), dtype=np.uint8))
    rnd = B.load_backbone("random")
    embed_dataset(rnd, str(src), str(tmp_path / "clean.h5"), progress=False)
    embed_dataset(rnd, str(src), str(tmp_path / "noisy.h5"), progress=False, noise=_kind(noise, "cutout"))
    (_, clean, fi, T), = read_embeddings(str(tmp_path / "clean.h5"))
    (_, noisy, fi2, T2), = read_embeddings(str(tmp_path / "noisy.h5"))
    assert embedding_info(str(tmp_path / "noisy.h5"))["video_noise"] == "cutout"
    assert embedding_info(str(tmp_path / "clean.h5"))["video_noise"] == "none"
    assert list(fi) == list(fi2) and T == T2 and not np.allclose(clean, noisy)


# --------------------------------------------------------------------------- the variants
@pytest.mark.parametrize("v", NOISY, ids=lambda v: v.name)
def test_a_noisy_variant_reaches_the_demo_embedding_and_the_video_evaluations(v):
    pipe = Pipeline.from_params(PARAMS, profile="tiny", params_arg="params.yaml")
    copies = {s.name.split("__")[0] for s in pipe.stages if s.variant == v.name}
    assert copies == {"embed_eval_demos", *NOISY_VIDEO_EVALS}    # no retraining: the models are the main run's
    emb = pipe.stage(f"embed_eval_demos__{v.name}")
    cmd = pipe.command(emb)
    assert "--deployment-domain" in cmd and f"video_noise.kind={v.overrides['video_noise.kind']}" in cmd
    assert pipe.params_hash(emb) != pipe.params_hash(pipe.stage("embed_eval_demos"))
    assert "--deployment-domain" not in pipe.command(pipe.stage("embed_annotated"))
    ev = pipe.stage(f"evaluate_s_onis_video__{v.name}")
    assert ev.inputs["emb"] == emb.outs[0].path and "evaluation.K=[4]" in pipe.command(ev)
    assert ev.inputs["transfer_s_onis"] == pipe.stage("evaluate_s_onis_video").inputs["transfer_s_onis"]
    results = [o.path for t in NOISY_VIDEO_EVALS for o in pipe.stage(f"{t}__{v.name}").outs]
    assert set(results) <= set(pipe.inputs(pipe.stage("ablations")))
    assert set(results) <= set(pipe.stage("report").inputs["ablations"])


def test_only_the_deployment_domain_stages_read_video_noise():
    pipe = Pipeline.from_params(PARAMS, profile="quick", params_arg="params.yaml")
    readers = {s.name.split("__")[0] for s in pipe.stages if any(p.startswith("video_noise") for p in s.params)}
    # the eval demos' embedding, and the prompt fine-tune's demonstration (rendered as they are deployed)
    assert readers == {"embed_eval_demos", "finetune_prompt"}


# --------------------------------------------------------------------------- the report
def _video_results(path, method, score, modality="video"):
    eps = [{"K": K, "level": lv, "episode": i, "task_id": 16 + i % 3, "seed": 100 * K + i, "score": float(score(K, i)),
            "success": False, "completed": 0, "m": 0.0, "b": 0.0, "steps": 10}
           for K in (1, 4) for lv in LEVELS for i in range(4)]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"method": method, "modality": modality, "specs": "oneshot", "episodes": eps,
                                "summary": []}))
    return str(path)


def test_the_noisy_table_pairs_each_method_with_its_clean_run(tmp_path, monkeypatch):
    from onis.report.ablations import write_ablations
    from onis.report.use_cases import write_use_cases

    monkeypatch.chdir(tmp_path)
    files = {"V-SPiRL": "spirl_video.json", "BC-Z": "bcz_video.json", "U-OnIS": "onis_u_onis_video.json",
             "S-OnIS": "onis_s_onis_video.json"}
    main, noisy = [], []
    for m, f in files.items():
        (tmp_path / "results/eval").mkdir(parents=True, exist_ok=True)
        main.append(_video_results(tmp_path / "results/eval" / f, m, lambda K, i: 1.0 if K == 4 else 0.0))
        # cutout: S-OnIS keeps half its K = 4 episodes, every other method loses them all
        noisy.append(_video_results(tmp_path / "results/variants/noisy_cutout/eval" / f, m,
                                    lambda K, i, m=m: float(i % 2) if m == "S-OnIS" else 0.0))
    main = [p.replace(str(tmp_path) + "/", "") for p in main]
    noisy = [p.replace(str(tmp_path) + "/", "") for p in noisy]
    text, metrics, figs = write_use_cases(main, noisy, VARIANTS, str(tmp_path / "figs"))
    cut = metrics["noisy_cutout"]
    assert cut["label"] == "Cutout" and cut["cells"]["S-OnIS"]["percent"] == 50.0
    assert cut["cells"]["BC-Z"]["percent"] == 0.0 and cut["cells"]["S-OnIS"]["episodes"] == 16   # K = 4 only
    assert cut["paired_difference"]["S-OnIS"]["mean"] == -50.0 and cut["paired_difference"]["V-SPiRL"]["mean"] == -100.0
    assert metrics["main"]["noisyvisual"]["cells"]["U-OnIS"]["percent"] == 100.0
    assert "noisy_color_jitter" not in metrics                            # no artifact, no row
    assert "| Cutout | 0.0 [" in text and "(8.3) |" in text and "| No noise | 100.0 [" in text
    assert figs and (tmp_path / "figs/noisyvisual.png").stat().st_size > 0
    # the language ablations' renderer ignores the noisy results (no refusal, no column)
    t, m = write_ablations(main, noisy, VARIANTS, ABLATION_TABLES)
    assert t == "" and m == {}


# --------------------------------------------------------------------------- novellanguage
@pytest.mark.parametrize("v", REPHRASED, ids=lambda v: v.name)
def test_a_rephrasing_variant_reaches_only_the_language_evaluations(v):
    pipe = Pipeline.from_params(PARAMS, profile="tiny", params_arg="params.yaml")
    copies = {s.name.split("__")[0] for s in pipe.stages if s.variant == v.name}
    assert copies == set(NOVEL_LANGUAGE_EVALS)
    ev = pipe.stage(f"evaluate_s_onis_language__{v.name}")
    assert f"--set evaluation.instruction_variant={v.overrides['evaluation.instruction_variant']}" in pipe.command(ev)
    assert pipe.params_hash(ev) != pipe.params_hash(pipe.stage("evaluate_s_onis_language"))
    # no training or selection stage reads it: the rephrasings never reach training or model selection
    assert not [s.name for s in pipe.stages if not s.name.startswith(("evaluate", "report", "embedding_maps",
                                                                       "rollout_gallery"))
                and any(k == "evaluation" or k == "evaluation.instruction_variant" for k in s.params)]


def test_the_eval_instruction_is_the_variants_phrase():
    from onis.data.instructions import REPHRASINGS as PHRASES, training_instructions
    from onis.evaluate.agent import eval_demo_source
    from onis.evaluate.harness import EpisodeSpec

    sp = EpisodeSpec(task_id=16, K=2, level="low", episode=0, seed=1, m=0.0, b=0.0)
    a, b = sp.subtasks
    assert eval_demo_source(None, "language")(sp).instruction == f"{a}, then {b}"
    for name, table in PHRASES.items():
        text = eval_demo_source(None, "language", name)(sp).instruction
        assert text == f"{table[a]}, then {table[b]}"
        assert text not in training_instructions()


def test_the_novellanguage_table_pools_every_k_and_pairs(tmp_path, monkeypatch):
    from onis.report.use_cases import write_use_cases

    monkeypatch.chdir(tmp_path)
    main, var = [], []
    for m, f in {"U-OnIS": "onis_u_onis_language.json", "S-OnIS": "onis_s_onis_language.json"}.items():
        main.append(_video_results(tmp_path / "results/eval" / f, m, lambda K, i: 1.0, "language"))
        # verbose: K = 1 episodes all fail, K = 4 ones all succeed
        var.append(_video_results(tmp_path / "results/variants/instr_verbose_instruction/eval" / f, m,
                                  lambda K, i: float(K == 4), "language"))
    main = [p.replace(str(tmp_path) + "/", "") for p in main]
    var = [p.replace(str(tmp_path) + "/", "") for p in var]
    text, metrics, _ = write_use_cases(main, var, VARIANTS)
    vb = metrics["instr_verbose_instruction"]
    assert vb["table"] == "novellanguage" and vb["cells"]["S-OnIS"]["episodes"] == 32      # K = 1 and 4, 4 levels
    assert vb["cells"]["S-OnIS"]["percent"] == 50.0 and vb["paired_difference"]["U-OnIS"]["mean"] == -50.0
    assert metrics["main"]["novellanguage"]["cells"]["S-OnIS"]["percent"] == 100.0
    assert "| Verbose instruction | 50.0 [" in text and "(54.2) |" in text and "noisyvisual" not in text


# --------------------------------------------------------------------------- prompt_sample_efficiency
class _Index:
    def __init__(self, n):
        from types import SimpleNamespace

        self.eps = [SimpleNamespace(key=f"demo_{i}") for i in range(n)]

    def episodes(self, kind="train"):
        return iter(self.eps if kind == "annotated" else [])


def test_the_prompt_reads_exactly_the_first_n_annotated_episodes():
    from onis.skills.s_onis import annotated_episodes

    idx = _Index(24)
    assert [e.key for e in annotated_episodes(idx, 8)] == [f"demo_{i}" for i in range(8)]
    assert len(annotated_episodes(idx, None)) == 24
    with pytest.raises(ValueError, match=r"skills\.s_onis\.annotations = 30: .* only 24"):
        annotated_episodes(idx, 30)


def test_an_annotation_size_variant_retrains_the_s_onis_chain_from_the_prompt():
    pipe = Pipeline.from_params(PARAMS, profile="quick", params_arg="params.yaml")
    sizes = [v for v in VARIANTS if v.table == "prompt_sample_efficiency"]
    assert [v.label for v in sizes] == ["4", "8", "16"]
    for v in sizes:
        copies = {s.name.split("__")[0] for s in pipe.stages if s.variant == v.name}
        assert copies == {"train_s_onis", "label_skills_s_onis", "train_skill_decoder_s_onis",
                          "train_transfer_s_onis", "evaluate_s_onis_video"}
        st = pipe.stage(f"train_s_onis__{v.name}")
        assert f"--set skills.s_onis.annotations={v.label}" in pipe.command(st)
        assert pipe.params_hash(st) != pipe.params_hash(pipe.stage("train_s_onis"))
    # tiny's data has 4 annotated episodes: only n = 4 is expanded there
    tiny = Pipeline.from_params(PARAMS, profile="tiny", params_arg="params.yaml")
    assert {s.variant for s in tiny.stages if s.variant and s.variant.startswith("annot")} == {"annot4"}


def test_the_sample_efficiency_table_has_a_column_per_k(tmp_path, monkeypatch):
    from onis.report.use_cases import write_use_cases

    monkeypatch.chdir(tmp_path)
    main = _video_results(tmp_path / "results/eval/onis_s_onis_video.json", "S-OnIS", lambda K, i: 1.0)
    # 4 annotated episodes: K = 1 half solved, K = 4 never
    few = _video_results(tmp_path / "results/variants/annot4/eval/onis_s_onis_video.json", "S-OnIS",
                         lambda K, i: float(K == 1 and i % 2 == 0))
    text, metrics, figs = write_use_cases([main.replace(str(tmp_path) + "/", "")],
                                          [few.replace(str(tmp_path) + "/", "")], VARIANTS, str(tmp_path / "f"))
    a4 = metrics["annot4"]
    assert a4["table"] == "prompt_sample_efficiency" and set(a4["cells"]) == {"K = 1", "K = 4"}
    assert a4["cells"]["K = 1"]["percent"] == 50.0 and a4["cells"]["K = 4"]["percent"] == 0.0
    assert a4["cells"]["K = 1"]["episodes"] == 16 and a4["paired_difference"]["K = 4"]["mean"] == -100.0
    assert "| 4 | 50.0 [" in text and "(–)" not in text.split("prompt_sample_efficiency")[1]
    assert (tmp_path / "f/prompt_sample_efficiency.png").exists()
