"""The dynamics-side ablations: each ablation is entries in the variant table, its override
reaches its commands and params hash, the report puts each artifact in its cell and pairs the
episodes, and pi_tr without h ignores h."""
from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from conftest import ROOT, transfer_config
from onis.pipeline import Pipeline
from onis.variants import ABLATION_TABLES, VARIANTS, Variant

PARAMS = str(ROOT / "params.yaml")
from onis.report.ablations import LANGUAGE_TABLES

# the S-OnIS-language ablations (pi_tr retrained); the use cases (noisyvisual) are tests/test_use_cases.py's
ABLATIONS = [v for v in VARIANTS if v.group == "ablations" and v.table in LANGUAGE_TABLES]


def _pipe(profile="tiny"):
    return Pipeline.from_params(PARAMS, profile=profile, params_arg="params.yaml")


def test_every_paper_column_is_a_variant():
    cols = {t: [v.label for v in VARIANTS if v.table == t] for t in ABLATION_TABLES}
    assert cols["temporal_contrastive"] == ["Fixed±1", "Fixed±10", "Random±10"]
    # the main model is the paper's "w/ Contra, wo/ VQ" (h continuous); the paper's model is a variant
    assert ABLATION_TABLES["ablation_contrastive"] == "w/ Contra, wo/ VQ"
    assert cols["ablation_contrastive"] == ["w/ Contra, w/ VQ", "wo/ Contra, w/ VQ", "wo/ Contra, wo/ VQ",
                                            "wo/ Recon", "OnIS wo/h"]
    assert cols["noisyvisual"] == ["Color jitter", "Gaussian noise", "Cutout"]
    with pytest.raises(ValueError, match="names both its table"):
        Variant("half", {"dynamics_encoder.vq": False}, table="ablation_contrastive")


@pytest.mark.parametrize("v", ABLATIONS, ids=lambda v: v.name)
def test_override_reaches_the_command_and_the_params_hash(v):
    pipe = _pipe()
    tr = pipe.stage(f"train_transfer_s_onis__{v.name}")
    main = pipe.stage("train_transfer_s_onis")
    cmd = pipe.command(tr)
    assert all(f"--set {s}" in cmd for s in v.sets) or cmd.endswith(" ".join(f"--set {s}" for s in v.sets))
    assert pipe.params_hash(tr) != pipe.params_hash(main)
    assert all(o.path.startswith(f"results/variants/{v.name}/") for o in tr.outs)
    # only the S-OnIS chain from pi_tr down is copied: skills, data, CLIP and U-OnIS are reused
    copies = {s.name.split("__")[0] for s in pipe.stages if s.variant == v.name}
    assert copies == {"train_transfer_s_onis", *v.targets}
    # the results join the ablations aggregate and the report
    results = [o.path for t in v.targets for o in pipe.stage(f"{t}__{v.name}").outs]
    assert set(results) <= set(pipe.inputs(pipe.stage("ablations")))
    assert set(results) <= set(pipe.stage("report").inputs["ablations"])


def test_only_the_pi_tr_section_or_the_encoder_key_differs():
    """A change of dynamics_encoder.contrastive_alpha reaches the main transfer stages and
    every copy of them (the ablations re-run with it), nothing upstream."""
    pipe = _pipe()
    readers = {s.name for s in pipe.stages if any(p == "dynamics_encoder" or p.startswith("dynamics_encoder.")
                                                  for p in s.params)}
    assert {s.split("__")[0] for s in readers} == {"train_transfer_s_onis", "train_transfer_u_onis"}
    assert {f"train_transfer_s_onis__{v.name}" for v in ABLATIONS} <= readers


# --------------------------------------------------------------------------- the report
def _results(path, specs, scores, method="S-OnIS"):
    """A results JSON with one episode per (K, level, i) and the given score function."""
    levels = ("stationary",) if specs == "unseen_stationary" else ("stationary", "low", "medium", "high")
    eps, summary = [], []
    for K in (1, 2, 4):
        for lv in levels:
            rows = []
            for i in range(6):
                s = float(scores(K, lv, i))
                rows.append({"K": K, "level": lv, "episode": i, "task_id": 16 + i % 3, "seed": 1000 * K + i,
                             "score": s, "success": s == 1.0, "completed": round(s * K), "m": 0.1, "b": 0.0,
                             "steps": 10})
            eps += rows
            m = float(np.mean([r["score"] for r in rows]))
            summary.append({"K": K, "level": lv, "score": m, "ci_low": 0.0, "ci_high": 1.0, "episodes": 6})
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"method": method, "modality": "language", "specs": specs, "episodes": eps,
                                "summary": summary}))
    return str(path)


def test_the_renderer_puts_each_artifact_in_its_cell(tmp_path, monkeypatch):
    from onis.report.ablations import write_ablations
    from onis.report.metrics import check_schema, collect

    monkeypatch.chdir(tmp_path)
    main = [_results(tmp_path / "results/eval/onis_s_onis_language.json", "oneshot", lambda K, lv, i: 1.0),
            _results(tmp_path / "results/eval/unseen_s_onis_language.json", "unseen_stationary", lambda K, lv, i: 1.0),
            _results(tmp_path / "results/eval/onis_u_onis_language.json", "oneshot", lambda K, lv, i: 0.0, "U-OnIS")]
    # Fixed+-1: half the non-stationary episodes fail, the unseen stationary ones all succeed;
    # w/ VQ: K = 2 medium all fail, everything else succeeds; wo/ Contra, wo/ VQ: K = 4 high all fail
    abl = [_results(tmp_path / "results/variants/pairs_fixed1/eval/onis_s_onis_language.json", "oneshot",
                    lambda K, lv, i: 1.0 if lv == "stationary" or i % 2 else 0.0),
           _results(tmp_path / "results/variants/pairs_fixed1/eval/unseen_s_onis_language.json", "unseen_stationary",
                    lambda K, lv, i: 1.0),
           _results(tmp_path / "results/variants/with_vq/eval/onis_s_onis_language.json", "oneshot",
                    lambda K, lv, i: 0.0 if (K, lv) == (2, "medium") else 1.0),
           _results(tmp_path / "results/variants/no_contra/eval/onis_s_onis_language.json", "oneshot",
                    lambda K, lv, i: 0.0 if (K, lv) == (4, "high") else 1.0)]
    text, m = write_ablations([f.replace(str(tmp_path) + "/", "") for f in main],
                              [f.replace(str(tmp_path) + "/", "") for f in abl], VARIANTS, ABLATION_TABLES)
    tc = m["pairs_fixed1"]
    assert tc["label"] == "Fixed±1" and tc["cells"]["Non-Stationary"]["percent"] == 50.0
    assert tc["cells"]["Unseen Stationary"]["percent"] == 100.0
    # paired over the table's episodes (54 non-stationary + 18 unseen stationary): 27 lost 1 -> -37.5 points
    assert tc["paired_difference"]["episodes"] == 3 * 3 * 6 + 3 * 6
    assert tc["paired_difference"]["mean"] == pytest.approx(-100 * 27 / 72, abs=0.01)
    assert tc["paired_difference"]["paper_direction"] == "holds"
    nv = m["with_vq"]
    assert nv["cells"]["2 | medium"]["percent"] == 0.0 and nv["cells"]["2 | high"]["percent"] == 100.0
    # the paper's direction comes from the paper's table: its own model (w/ VQ) is above its wo/ VQ column,
    # so losing 6 of 216 episodes is "reversed" there; wo/ Contra, wo/ VQ is below it, so the same loss "holds"
    assert nv["paired_difference"]["paper_expects"] == "above"
    assert nv["paired_difference"]["paper_direction"] == "reversed"
    nc = m["no_contra"]["paired_difference"]
    assert nc["paper_expects"] == "below" and nc["paper_direction"] == "holds"
    assert tc["paired_difference"]["paper_expects"] == "below"
    assert m["main"]["ablation_contrastive"]["cells"]["4 | high"]["percent"] == 100.0
    assert "no_h" not in m                                           # no artifact, no column
    # the markdown: the paper's number beside ours, the right row, the main model's column first
    assert "| 2 | medium | 100.0 [" in text and "(82.4) | 0.0 [0, " in text and "(84.4) | 100.0 [" in text
    assert "| Non-Stationary | 100.0 [93, 100] (62.5) | 50.0 [" in text   # 54 of 54: exact, not zero-wide
    full = collect("tiny", "x", [p.replace(str(tmp_path) + "/", "") for p in main])
    full["ablations"] = m
    check_schema(full)
    bad = json.loads(json.dumps(full))
    bad["ablations"]["with_vq"]["cells"]["2 | medium"]["percent"] = 140.0
    with pytest.raises(ValueError, match="ablations.with_vq"):
        check_schema(bad)


def test_results_outside_every_variant_root_are_refused(tmp_path, monkeypatch):
    from onis.report.ablations import write_ablations

    monkeypatch.chdir(tmp_path)
    main = _results(tmp_path / "results/eval/onis_s_onis_language.json", "oneshot", lambda K, lv, i: 1.0)
    stray = _results(tmp_path / "results/elsewhere/onis_s_onis_language.json", "oneshot", lambda K, lv, i: 1.0)
    with pytest.raises(ValueError, match="no ablation variant"):
        write_ablations([main], [stray], VARIANTS, ABLATION_TABLES)


# --------------------------------------------------------------------------- OnIS wo/h
def test_pi_tr_without_h_ignores_it_and_reloads():
    from onis.dynamics.skill_transfer import SkillTransfer
    from onis.dynamics.train import Episode, load_model, train_transfer

    pol = SkillTransfer(10, 2, 5, 4, hidden=16, n_layers=2, use_h=False)
    s, z = torch.randn(3, 10), torch.randn(3, 2)
    torch.testing.assert_close(pol(s, z, torch.randn(3, 5)), pol(s, z, torch.randn(3, 5)))
    assert pol.net.net[0].in_features == 12
    rng = np.random.default_rng(0)
    eps = [Episode(rng.normal(size=(30, 10)).astype(np.float32), rng.uniform(-1, 1, (30, 4)).astype(np.float32),
                   np.tile(np.eye(2, dtype=np.float32)[i % 2], (30, 1))) for i in range(4)]
    cfg = transfer_config(steps=3, batch_size=16, dynamics_embedding=False)
    model = train_transfer(eps, cfg, progress=False)
    again = load_model(model.state_dict())
    assert again.policy.use_h is False and again.config.skill_transfer.dynamics_embedding is False
    h = torch.randn(3, cfg.dynamics_encoder.codebook_dim)
    torch.testing.assert_close(again.policy(s, z, h), model.policy(s, z, torch.zeros_like(h)))
    # a checkpoint from before the switch (no key) loads as pi_tr with h
    blob = transfer_config(steps=3).to_dict()
    del blob["skill_transfer"]["dynamics_embedding"]
    from onis.dynamics.train import TransferConfig

    assert TransferConfig.from_dict(blob).skill_transfer.dynamics_embedding is True


# --------------------------------------------------------------------------- fig:dynamics_robustness
def test_robustness_episodes_span_the_bins_at_b_zero():
    from onis.config import load_config
    from onis.evaluate.stage import SPEC_SETS

    cfg = load_config(PARAMS, "quick")
    specs = SPEC_SETS["robustness"](cfg)
    m = np.array([s.m for s in specs])
    assert {s.b for s in specs} == {0.0} and {s.level for s in specs} == {"stationary"}
    assert m.min() >= -0.6 and m.max() <= 0.6 and (np.abs(m) > 0.45).sum() > 0.15 * len(m)
    assert {s.seed for s in specs}.isdisjoint({s.seed for s in SPEC_SETS["oneshot"](cfg)})
    pipe = _pipe("quick")
    names = {s.name for s in pipe.stages if s.name.startswith("evaluate_robust_")}
    assert names == {"evaluate_robust_s_onis_language", "evaluate_robust_u_onis_language",
                     "evaluate_robust_bcz_language", "evaluate_robust_dt_language", "evaluate_robust_mgdt_language",
                     "evaluate_robust_spirl_language"}
    assert all("--specs robustness" in pipe.command(pipe.stage(n)) for n in names)
    assert set(pipe.stage("report").inputs["robustness"]) == {o.path for n in names for o in pipe.stage(n).outs}


def test_robustness_is_relative_to_the_trained_range(tmp_path):
    from onis.report.robustness import write_robustness

    eps = []
    for i, m in enumerate(-0.5875 + 0.025 * np.arange(48)):     # no |m| on a bin edge
        # inside |m| <= 0.3: 3 of 4 succeed; beyond 0.45: none; between: all
        a = abs(m)
        score = (1.0 if i % 4 else 0.0) if a <= 0.3 else (1.0 if a < 0.45 else 0.0)
        eps.append({"K": 1, "level": "stationary", "m": float(m), "b": 0.0, "score": score, "episode": i,
                    "task_id": 16, "seed": i})
    p = tmp_path / "robust_s_onis_language.json"
    p.write_text(json.dumps({"method": "S-OnIS", "modality": "language", "specs": "robustness", "episodes": eps,
                             "summary": []}))
    other = tmp_path / "onis_s_onis_language.json"
    other.write_text(json.dumps({"method": "S-OnIS", "modality": "language", "specs": "oneshot", "episodes": eps,
                                 "summary": []}))
    text, figs, entry = write_robustness([str(p), str(other)], [0.0, 0.15, 0.3, 0.45, 0.6], 0.3, str(tmp_path))
    r = entry["methods"]["S-OnIS"]
    inside = [e["score"] for e in eps if abs(e["m"]) <= 0.3 + 1e-9]
    assert r["trained"]["percent"] == pytest.approx(100 * np.mean(inside), abs=0.01)
    assert r["relative"]["0.45-0.60"] == 0.0 and r["cells"]["0.45-0.60"]["percent"] == 0.0
    assert r["relative"]["0.30-0.45"] == pytest.approx(1.0 / np.mean(inside), abs=1e-3)
    assert list(entry["methods"]) == ["S-OnIS"]                     # the oneshot file is not read
    assert "| S-OnIS |" in text and (tmp_path / "dynamics_robustness.png").stat().st_size > 1000


# --------------------------------------------------------------------------- fig:an1 / fig:tsne-feat-appendix
def _maps(path, shift):
    rng = np.random.default_rng(0)
    centres = {n: rng.normal(size=8) * 3 for n in ("slide puck", "close drawer")}
    skills = [(centres[n] + rng.normal(size=8) * 0.1).tolist() for n in centres for _ in range(10)]
    path_pts = lambda: [(centres["slide puck"] * (1 - a) + centres["close drawer"] * a + shift).tolist()  # noqa: E731
                        for a in np.linspace(0, 1, 12)]
    task = {"task_id": 16, "subtasks": ["slide puck", "close drawer"], "seed": 1, "m": 0.1, "b": 1.5,
            "demo": path_pts(), "rollout": {"points": path_pts(), "completed": 2 - int(shift != 0), "success": shift == 0}}
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"kind": "embedding_maps", "tasks": [task],
                                "skills": {"points": skills, "subtask": [n for n in centres for _ in range(10)]}}))
    return str(path)


def test_maps_project_main_and_wo_h_together(tmp_path, monkeypatch):
    from onis.report.ablations import write_ablations
    from onis.report.maps import write_maps

    monkeypatch.chdir(tmp_path)
    main = _maps(tmp_path / "results/eval/embedding_maps.json", 0.0)
    wo_h = _maps(tmp_path / "results/variants/no_h/eval/embedding_maps.json", 0.5)
    rel = lambda p: p.replace(str(tmp_path) + "/", "")  # noqa: E731
    text, figs = write_maps(rel(main), [rel(wo_h)], str(tmp_path))
    assert "| 16 | slide puck -> close drawer | 2/2 | 1/2 |" in text
    assert (tmp_path / "tsne_maps.png").stat().st_size > 1000 and figs
    text, _ = write_maps(rel(main), [], str(tmp_path))                  # without the variant: OnIS only
    assert "| 2/2 | – |" in text
    assert write_maps(None, [rel(wo_h)], str(tmp_path)) == ("", [])
    # the maps file of an ablation variant is no evaluation result for the ablation tables
    res = _results(tmp_path / "results/eval/onis_s_onis_language.json", "oneshot", lambda K, lv, i: 1.0)
    _, m = write_ablations([rel(res)], [rel(wo_h)], VARIANTS, ABLATION_TABLES)
    assert "no_h" not in m
