"""The ceiling (pi_tr with the true skills), where episodes fail, and results/metrics.json."""
from __future__ import annotations

import copy
import json

import numpy as np
import pytest
import torch

from onis.constants import CEILING_MODALITY, TASKS
from onis.report import ceiling, metrics


class _Env:
    def __init__(self, subtasks):
        self.subtasks = tuple(subtasks)


def _transfer(skill_dim: int = 3):
    from conftest import transfer_config
    from onis.dynamics.train import train_transfer
    from tests.test_dynamics import _episodes

    torch.set_num_threads(1)
    eps = [type(e)(np.pad(e.states, ((0, 0), (0, 140 - e.states.shape[1]))), e.actions,
                   np.zeros((len(e.states), skill_dim), np.float32)) for e in _episodes()]
    return train_transfer(eps, transfer_config(steps=2, batch_size=8), progress=False)


def test_true_skill_policy_follows_the_environment_stage():
    from onis.evaluate.onis_policy import TrueSkillPolicy

    skill_set = np.eye(3, dtype=np.float32)
    pol = TrueSkillPolicy(_transfer(), skill_set, {"slide puck": 2, "open door": 0, "push button": 1})
    pol.reset([_Env(["slide puck", "open door"]), _Env(["push button"])], [None, None])
    obs = np.zeros((2, 140), np.float32)
    for stages, want in (((0, 0), [2, 1]), ((1, 0), [0, 1]), ((2, 1), [0, 1])):   # past the end: the last skill
        pol.act(obs, [{"stage": s} for s in stages], np.array([True, True]))
        assert [t[-1]["skill"] for t in pol.trace] == want
    with pytest.raises(ValueError, match="no true skill"):
        pol.reset([_Env(["close drawer"])], [None])


def _record(task_id, K, completed, level="stationary"):
    return {"task_id": task_id, "K": K, "level": level, "completed": completed, "score": completed / K,
            "success": completed == K, "steps": 10}


def test_failures_count_where_episodes_stop():
    t = TASKS[0]
    f = ceiling.failures([_record(0, 4, 4), _record(0, 4, 1), _record(0, 1, 0)])
    assert f[t[0]] == (3, 1)          # reached by all three, the K = 1 episode stopped there
    assert f[t[1]] == (2, 1)          # reached by the full run and the 1-of-4 run, which stopped there
    assert f[t[2]] == (1, 0) and f[t[3]] == (1, 0)


def _results(tmp_path, method, modality, scores, specs="oneshot"):
    from onis.evaluate.harness import summarise

    episodes = []
    for (K, lv), s in scores.items():
        n = 4
        done = int(round(s * K * n))   # the cell's subtasks, spread over its n episodes
        episodes += [_record(0, K, done // n + (i < done % n), lv) for i in range(n)]
    summary = summarise(episodes)
    p = tmp_path / f"{method}_{modality}_{specs}.json"
    p.write_text(json.dumps({"method": method, "modality": modality, "specs": specs, "summary": summary,
                             "episodes": episodes}))
    return str(p)


def test_metrics_json_has_every_cell_and_its_schema(tmp_path):
    paths = [_results(tmp_path, "S-OnIS", "video", {(1, "stationary"): 0.75, (4, "high"): 0.5}),
             _results(tmp_path, "BC-Z", "language", {(1, "low"): 0.25}),
             _results(tmp_path, "S-OnIS", CEILING_MODALITY, {(1, "stationary"): 1.0}),
             _results(tmp_path, "S-OnIS", "language", {(2, "stationary"): 0.5}, specs="unseen_stationary")]
    m = metrics.collect("tiny", "random", paths)
    metrics.check_schema(m)
    assert m["oneshot"]["S-OnIS"]["video"] == {"K1": {"stationary": 75.0}, "K4": {"high": 50.0}}
    assert m["oneshot"]["BC-Z"]["language"]["K1"]["low"] == 25.0
    assert m["ceiling"]["S-OnIS"][CEILING_MODALITY]["K1"]["stationary"] == 100.0
    assert m["unseen_stationary"]["S-OnIS"]["language"]["K2"]["stationary"] == 50.0
    assert m["episodes"]["oneshot"]["S-OnIS"]["video"] == 8
    assert m["paper"]["oneshot"]["S-OnIS"]["video"]["K1"]["stationary"] == 100.0
    assert m["paper"]["oneshot"]["Multi-DT"]["language"]["K1"]
    # the check can fail
    bad = copy.deepcopy(m)
    bad["oneshot"]["S-OnIS"]["video"]["K1"]["stationary"] = 175.0
    with pytest.raises(ValueError, match="K1.stationary"):
        metrics.check_schema(bad)
    bad = copy.deepcopy(m)
    bad["oneshot"]["S-OnIS"]["sound"] = bad["oneshot"]["S-OnIS"].pop("video")
    with pytest.raises(ValueError, match="unknown modality"):
        metrics.check_schema(bad)


def test_metrics_skills_block_from_semantic_eval():
    row = {"accuracy": 0.9, "sequence_match": 0.75}
    sem = {"encoders": {"u_onis": {"video": dict(row), "language": {**row, "clause_accuracy": 0.5}}},
           "validation": {"encoders": {"s_onis": {"video": dict(row), "language": {**row, "clause_accuracy": 1.0}}}}}
    m = metrics.collect("tiny", "random", [])
    m["skills"] = metrics.skills_block(sem)
    metrics.check_schema(m)
    assert m["skills"]["U-OnIS"]["language"]["eval"] == {"per_step": 90.0, "sequence_match": 75.0, "clause_accuracy": 50.0}
    assert m["skills"]["U-OnIS"]["video"]["eval"]["clause_accuracy"] is None
    assert m["skills"]["S-OnIS"]["language"]["val"]["clause_accuracy"] == 100.0
    bad = copy.deepcopy(m)
    bad["skills"]["U-OnIS"]["video"]["eval"]["per_step"] = 190.0
    with pytest.raises(ValueError, match="skills.U-OnIS.video.eval.per_step"):
        metrics.check_schema(bad)
    bad = copy.deepcopy(m)
    del bad["skills"]["U-OnIS"]["video"]["eval"]["sequence_match"]
    with pytest.raises(ValueError, match="skills.U-OnIS.video.eval"):
        metrics.check_schema(bad)


def test_ceiling_table_sits_beside_the_demonstration_rows(tmp_path):
    paths = [_results(tmp_path, "S-OnIS", "video", {(1, "stationary"): 0.75}),
             _results(tmp_path, "S-OnIS", CEILING_MODALITY, {(1, "stationary"): 1.0})]
    text = ceiling.write_ceiling(paths)
    assert "| K | non-st. | S-OnIS true skills | S-OnIS video demo | S-OnIS language demo |" in text
    assert "| 1 | stationary | 100.0 [" in text and "| 75.0 [" in text
    assert "## Where episodes fail" in text
    assert ceiling.write_ceiling(paths[:1]).startswith("## Where episodes fail")   # no ceiling run: no ceiling table


def test_gallery_picks_the_first_success_and_failure_of_each_k():
    from onis.evaluate.gallery import pick_episodes

    recs = [_record(0, 1, 0), _record(1, 1, 1), _record(2, 1, 1), _record(3, 4, 2), _record(4, 2, 2)]
    picked = [(r["task_id"], ok) for r, ok in pick_episodes(recs)]
    assert picked == [(1, True), (0, False), (3, False)]   # K = 4 has no success: no success GIF


def test_validation_split_is_train_tasks_in_training_dynamics():
    from conftest import ROOT
    from onis.config import load_config
    from onis.constants import EVAL_TASK_IDS, TRAIN_TASK_IDS
    from onis.evaluate.selection import validation_specs
    from onis.evaluate.stage import specs_from_config

    cfg = load_config(ROOT / "params.yaml", "quick")
    val = validation_specs(cfg)
    m = cfg.dynamics.train_m
    assert {s.task_id for s in val} <= set(TRAIN_TASK_IDS) and not {s.task_id for s in val} & set(EVAL_TASK_IDS)
    assert all(s.b == 0.0 and min(m) <= s.m <= max(m) for s in val)
    assert sorted({s.K for s in val}) == sorted(cfg.skill_transfer.selection.K)
    assert not {s.seed for s in val} & {s.seed for s in specs_from_config(cfg)}   # own seeds


def test_trained_vs_unseen_dynamics_split_by_abs_m(tmp_path):
    """Each episode lands in the column of its |m|: inside the training range or beyond it."""
    recs = [dict(_record(0, 1, 1), m=0.1), dict(_record(0, 1, 0), m=-0.3), dict(_record(0, 1, 0), m=-0.4),
            dict(_record(0, 1, 0), m=0.44)]
    p = tmp_path / "ceiling.json"
    p.write_text(json.dumps({"method": "S-OnIS", "modality": CEILING_MODALITY, "specs": "oneshot",
                             "summary": [{"K": 1, "level": "stationary", "episodes": 4, "score": 0.25,
                                          "ci_low": 0.0, "ci_high": 1.0}], "episodes": recs}))
    text = ceiling.write_ceiling([str(p)], m_train=0.3)
    row = next(line for line in text.splitlines() if line.startswith("| S-OnIS true skills | 50.0"))
    assert "| 50.0 [" in row and "(2) | 0.0 [0, " in row   # |m| <= 0.3: 1 of 2; beyond: 0 of 2
    assert "## Trained vs unseen dynamics" not in ceiling.write_ceiling([str(p)])   # no range given: no split


def test_u_onis_is_selected_by_its_language_path(tmp_path):
    """U-OnIS's pi_tr is trained on theta_l's per-window codes: its validation rollouts run
    its language path on the validation task's own instruction, not a fixed code per subtask."""
    from conftest import ROOT
    from onis.config import load_config
    from onis.data.instructions import episode_instruction
    from onis.evaluate.onis_policy import UOnISPolicy
    from onis.evaluate.selection import validation_policy, validation_specs
    from onis.skills.u_onis import UOnISModel

    arch = dict(text_dim=5, video_dim=8, state_dim=140, action_dim=4, H=5, n_video_tokens=4, d_model=16, n_heads=4,
                n_layers=1, codebook_size=20, codebook_dim=10, bc_hidden=32, bc_layers=2)
    torch.manual_seed(0)
    model = UOnISModel(**arch).eval()
    cfg = load_config(ROOT / "params.yaml", "quick")
    specs = validation_specs(cfg)
    instr = sorted({episode_instruction(sp.subtasks) for sp in specs})
    g = np.random.default_rng(0)
    texts = {s: g.normal(size=5).astype(np.float32) for s in instr}
    path = tmp_path / "u_onis.pt"
    torch.save({"kind": "u_onis", "arch": arch, "state_dict": model.state_dict(), "train_instructions": instr,
                "train_texts": np.stack([texts[s] for s in instr]), "instructions": [], "texts": np.zeros((0, 5))},
               path)
    make = validation_policy(cfg, "u_onis", "unused.h5", "unused.json", u_onis=str(path))
    pol = make(_transfer(skill_dim=10))
    assert isinstance(pol, UOnISPolicy)
    sp = specs[0]
    pol.reset([_Env(sp.subtasks)], [sp])
    obs = g.normal(size=(1, 140)).astype(np.float32)
    pol.act(obs, [{"stage": 0}], np.array([True]))
    window = model.norm_states(torch.as_tensor(np.repeat(obs, 5, 0)[None]))
    want = model.z_l(torch.as_tensor(texts[episode_instruction(sp.subtasks)])[None], window).indices.item()
    assert pol.trace[0][-1]["skill"] == want
    with pytest.raises(Exception, match="U-OnIS encoder"):
        validation_policy(cfg, "u_onis", "unused.h5", "unused.json", u_onis=None)


def test_u_onis_ceiling_reads_no_decoder_the_held_policy_does(tiny_run, monkeypatch):
    """evaluate_ceiling_u_onis has no Phi_dec among its inputs: the agent loads it only for the
    deployed policy of held codes (evaluation.u_onis_codes: held)."""
    from conftest import ROOT
    from onis.config import load_config
    from onis.evaluate.agent import OnISAgent
    from onis.utils.errors import ModelNotTrained

    repo, _, _ = tiny_run
    monkeypatch.chdir(repo)
    cfg = load_config(ROOT / "params.yaml", "tiny", overrides={"evaluation.u_onis_codes": "held"})
    agent = OnISAgent("u_onis", "results/dynamics/transfer_u_onis.pt", evaluation=cfg.evaluation, skills=cfg.skills,
                      u_onis="results/skills/u_onis.pt", backbone="results/clip/backbone.json")
    assert agent.ceiling_policy({"slide puck": 0}) is not None
    with pytest.raises(ModelNotTrained, match="U-OnIS skill decoder"):
        agent.policy(lambda sp: None)
    held = OnISAgent("u_onis", "results/dynamics/transfer_u_onis.pt", evaluation=cfg.evaluation, skills=cfg.skills,
                     u_onis="results/skills/u_onis.pt", decoder="results/skills/decoder_u_onis.pt",
                     backbone="results/clip/backbone.json")
    assert held.policy(lambda sp: None).held is not None
