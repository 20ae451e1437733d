"""tbl: long_horizon: the 10-object scene's task universe, its own chain in the DAG
(one variant, sizes per profile), the stages reading the scene's tasks, the report's table."""
from __future__ import annotations

import json

import numpy as np
import pytest

from conftest import ROOT
from onis.constants import (LONG_HORIZON_TASK_BASE, SCENE_SUBTASKS, TASK_ORDERS, TASK_SETS, TASKS, TRAIN_TASK_IDS,
                            EVAL_TASK_IDS, task_set)
from onis.pipeline import Pipeline, dvc_stages
from onis.variants import VARIANTS, Variant

PARAMS = str(ROOT / "params.yaml")
LH = TASK_SETS["long_horizon"]
LH_VARIANT = next(v for v in VARIANTS if v.name == "long_horizon")
LH_SETS = ["env.scene=long_horizon", f"env.subtasks={json.dumps(list(SCENE_SUBTASKS['long_horizon']))}"]


def _cfg(*sets, profile="tiny"):
    from onis.config import load_config, parse_overrides

    return load_config(PARAMS, profile=profile, overrides=parse_overrides(list(sets)))


# --------------------------------------------------------------------------- the task universe
def test_long_horizon_tasks_are_fixed_orders_of_its_ten_subtasks():
    assert len(LH.subtasks) == 10 and LH.max_K == 10
    orders = list(LH.tasks.values())
    assert len(orders) == 24 and len(set(orders)) == 24
    assert all(sorted(o) == sorted(LH.subtasks) for o in orders)
    assert len(LH.train_ids) == 16 and len(LH.eval_ids) == 8 and not set(LH.train_ids) & set(LH.eval_ids)
    assert min(LH.tasks) == LONG_HORIZON_TASK_BASE and not set(LH.tasks) & set(range(len(TASKS)))
    # every eval task with K >= 2 is an order that no train order begins with
    train_2 = {LH.tasks[i][:2] for i in LH.train_ids}
    assert not any(LH.tasks[i][:2] in train_2 for i in LH.eval_ids)
    # the standard scene is what it was; one id -> one order across scenes
    st = TASK_SETS["standard"]
    assert st.tasks == dict(enumerate(TASKS)) and st.train_ids == TRAIN_TASK_IDS and st.eval_ids == EVAL_TASK_IDS
    assert TASK_ORDERS[3] == TASKS[3] and TASK_ORDERS[LONG_HORIZON_TASK_BASE] == LH.tasks[LONG_HORIZON_TASK_BASE]


def test_a_train_split_that_leaves_a_subtask_uncovered_is_refused():
    """The coverage rule: every subtask begins a train order, and follows every other in one."""
    from onis.constants import TaskSet, coverage_gaps

    train = [LH.tasks[i] for i in LH.train_ids]
    assert coverage_gaps(LH.subtasks, train) == []
    assert coverage_gaps(TASK_SETS["standard"].subtasks, [TASKS[i] for i in TRAIN_TASK_IDS]) == []
    late = LH.subtasks[5]                              # insert stick: begins no train order
    no_first = {i: o for i, o in LH.tasks.items() if o[0] != late}
    with pytest.raises(ValueError, match="no train task begins with 'insert stick'"):
        TaskSet("long_horizon", LH.subtasks, no_first, tuple(i for i in LH.train_ids if i in no_first), LH.eval_ids)
    old = [tuple(LH.subtasks[int(c)] for c in o) for o in ("7160294853", "1594872630", "7326584901")]
    gaps = coverage_gaps(LH.subtasks, old)
    assert any("begins with" in g for g in gaps) and any("never follow" in g for g in gaps)
    assert coverage_gaps(("a", "b", "c"), [("a", "b", "c"), ("b", "a", "c"), ("c", "b", "a")]) == \
        ["1 subtask pairs never follow each other (c -> a)"]


def test_the_scene_of_a_config_picks_its_tasks_everywhere():
    from onis.clip.domain import train_prefixes
    from onis.data.generate import scene_task_ids, task_list, train_task_ids
    from onis.evaluate.selection import validation_specs
    from onis.evaluate.stage import env_kwargs, specs_from_config

    std, lh = _cfg(), _cfg(*LH_SETS)
    assert task_set(std).scene == "standard" and "scene" not in env_kwargs(std)
    assert env_kwargs(lh)["scene"] == "long_horizon"
    assert task_list(lh) == dict(LH.tasks) and train_task_ids(lh) == list(LH.train_ids)
    assert scene_task_ids(lh, "eval") == list(LH.eval_ids)
    assert {s.task_id for s in specs_from_config(lh)} <= set(LH.eval_ids)
    assert {s.task_id for s in validation_specs(lh)} <= set(LH.train_ids)
    assert specs_from_config(lh)[0].subtasks == LH.tasks[specs_from_config(lh)[0].task_id][:1]
    # the domain CLIP corpus follows train orders only: no clip's prefix is longer than a train order shares
    train_prefix = {LH.tasks[i][:k] for i in LH.train_ids for k in range(4)}
    for s, pairs in train_prefixes(lh, 3).items():
        assert all(p in train_prefix and LH.tasks[tid][len(p)] == s for p, tid in pairs)
    assert set(train_prefixes(lh, 3)) == set(LH.subtasks)


def test_scene_keys_are_validated_naming_the_key():
    from onis.config import ConfigError

    with pytest.raises(ConfigError, match=r"env\.scene = 'castle': must be one of"):
        _cfg("env.scene=castle")
    with pytest.raises(ConfigError, match=r"env\.subtasks = .*: scene long_horizon has the subtasks"):
        _cfg("env.scene=long_horizon")
    with pytest.raises(ConfigError, match=r"data\.task_ids\[0\] = 5: must be a train task of the scene long_horizon"):
        _cfg(*LH_SETS, "data.task_ids=[5]")


# --------------------------------------------------------------------------- its own chain
def test_one_variant_is_the_whole_chain_with_its_own_artifacts():
    for profile, cfgs in (("tiny", [0, 12]), ("quick", list(range(13)))):
        pipe = Pipeline.from_params(PARAMS, profile=profile, params_arg="params.yaml")
        copies = [s for s in pipe.stages if s.variant == "long_horizon"]
        names = {s.name.split("__")[0] for s in copies}
        assert {"generate_data", "generate_annotated", "generate_eval_demos", "generate_val_demos", "index_data",
                "domain_corpus", "train_domain_clip", "train_s_onis", "label_skills_s_onis",
                "train_skill_decoder_s_onis", "train_transfer_s_onis", "evaluate_s_onis_language",
                "evaluate_s_onis_video", "evaluate_ceiling_s_onis"} <= names
        assert not names & {"train_u_onis", "train_bcz", "evaluate_u_onis_video"}   # only what its targets need
        root = LH_VARIANT.out_root + "/"
        produced = {o.path for s in copies for o in s.outs}
        for s in copies:   # reads nothing of the 4-object chain
            assert all(p in produced for p in s.input_paths()), s.name
            assert all(o.path.startswith(root) for o in s.outs)
        gen = pipe.stage("generate_data__long_horizon")
        assert list(pipe.stage_config_ids(gen)) == cfgs
        assert [j.cfg for j in pipe.jobs() if j.stage == gen.name] == cfgs
        assert [j.cfg for j in pipe.jobs() if j.stage == "generate_data"] == list(pipe.config_ids)
        assert dvc_stages(pipe)[gen.name]["foreach"] == cfgs   # DVC: the same configs
        cmd = pipe.command(gen, 0)
        assert "--set env.scene=long_horizon" in cmd
        assert (f"--set 'data.config_ids={json.dumps(cfgs)}'" in cmd) == (profile == "tiny")   # quick: all 13
        ev = pipe.stage("evaluate_s_onis_video__long_horizon")
        assert ev.outs[0].path in pipe.inputs(pipe.stage("report"))
        assert pipe.variant_config(ev.sets).evaluation.K == ([1, 2, 10] if profile == "tiny" else list(range(1, 11)))


def test_profile_overrides_merge_onto_the_overrides():
    v = Variant("sized", {"skill_transfer.steps": 7, "evaluation.K": [1]}, targets=("evaluate_s_onis_video",),
                profile_overrides={"quick": {"evaluation.K": [4], "data.seed": 3}})
    assert v.for_profile("tiny") is v and v.for_profile(None) is v
    q = v.for_profile("quick")
    assert dict(q.overrides) == {"skill_transfer.steps": 7, "evaluation.K": [4], "data.seed": 3}
    assert q.sets == ("skill_transfer.steps=7", "evaluation.K=[4]", "data.seed=3")


# --------------------------------------------------------------------------- the scene's expert
def test_expert_backs_out_from_under_raised_objects_in_the_long_horizon_scene_only():
    from onis.envs import Expert, MultiStageMetaWorld
    from onis.envs.experts import RETREAT_Y

    std = Expert(MultiStageMetaWorld())
    assert std.overhangs == () and not std.descend_first          # the standard scene's expert is unchanged
    lh = Expert(MultiStageMetaWorld(scene="long_horizon", subtasks=["press coffee button"]))
    assert lh.descend_first and lh.retreat_y(np.array([-0.4, 0.5, 0.1])) < RETREAT_Y   # under the coffee machine
    assert lh.retreat_y(np.array([0.2, 0.5, 0.1])) == RETREAT_Y


def test_expert_completes_an_order_that_ran_into_the_coffee_machine():
    """An order (a train order of an earlier split) stopped at the coffee button after the stick
    (the hand lifted into the machine)."""
    from onis.envs import MultiStageMetaWorld
    from onis.envs.experts import run_expert

    order = tuple(LH.subtasks[int(c)] for c in "7326584901")
    k = order.index("press coffee button") + 1
    assert order[k - 2] == "insert stick"
    env = MultiStageMetaWorld(scene="long_horizon", subtasks=order[:k], seed=102)
    _, infos = run_expert(env, seed=102)
    assert infos[-1]["success"] and infos[-1]["n_completed"] == k


# --------------------------------------------------------------------------- the report
def _results(path, modality, Ks, score):
    eps = [{"task_id": tid, "K": K, "level": "stationary", "episode": e, "seed": 7, "score": score(K, e),
            "completed": round(score(K, e) * K), "success": score(K, e) == 1.0, "steps": 100 * K}
           for K in Ks for tid in LH.eval_ids[:2] for e in range(3)]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"method": "S-OnIS", "modality": modality, "specs": "oneshot", "episodes": eps}))
    return str(path)


def test_report_table_has_every_K_beside_the_paper(tmp_path, monkeypatch):
    from onis.report.long_horizon import write_long_horizon

    monkeypatch.chdir(tmp_path)
    root = tmp_path / LH_VARIANT.out_root / "eval"
    paths = [_results(root / "onis_s_onis_language.json", "language", range(1, 11), lambda K, e: 1.0 if K < 3 else 0.5),
             _results(root / "onis_s_onis_video.json", "video", (1, 2, 10), lambda K, e: 0.0),
             _results(root / "ceiling_s_onis.json", "true_skills", (1, 2), lambda K, e: 1.0 if K == 1 else 0.5)]
    rel = [p.replace(str(tmp_path) + "/", "") for p in paths]
    text, metrics = write_long_horizon(rel, VARIANTS, "quick")
    assert "`data.episodes_per_task=1`" in text and "`env.scene=long_horizon`" in text   # the profile's sizes
    head = next(line for line in text.splitlines() if line.startswith("| | K = 1"))
    assert head.count("K = ") == 10
    lang = next(line for line in text.splitlines() if line.startswith("| OnIS (Language Instruction)"))
    vid = next(line for line in text.splitlines() if line.startswith("| OnIS (Video Demonstration)"))
    assert "100.0" in lang and "(99.3)" in lang and "(26.0)" in lang and "50.0" in lang
    assert vid.count("–") == 7 and "(0.0)" in vid   # K = 3..9 not run: no number of ours, the paper's shown
    ceil = next(line for line in text.splitlines() if line.startswith("| pi_tr with the true skills"))
    assert "100.0" in ceil and "(" not in ceil.split("|")[2] and ceil.count("–") == 8   # no paper number: ours
    # where the episodes fail: the ceiling's K = 2 episodes did their first subtask and stopped at the second
    fail = text[text.index("Where the episodes fail"):]
    ceil_fail = next(line for line in fail.splitlines() if line.startswith("| pi_tr with the true skills"))
    second = [LH.tasks[t][1] for t in LH.eval_ids[:2]]
    m = metrics["long_horizon"]
    stops = m["failures"]["true_skills"]
    assert all(stops[s]["stopped"] >= 3 for s in second) and sum(v["stopped"] for v in stops.values()) == 6
    assert "(3/3)" in ceil_fail or "(6/6)" in ceil_fail
    assert m["table"] == "long_horizon" and len(m["cells"]) == 10 + 3 + 2
    assert m["cells"]["language | K = 10"]["percent"] == 50.0 and m["cells"]["language | K = 10"]["episodes"] == 6
    assert {k for k in m["cells"] if k.startswith("video")} == {"video | K = 1", "video | K = 2", "video | K = 10"}
    assert text.index("| OnIS (Language Instruction)") < text.index("| OnIS (Video Demonstration)")   # the paper's order
    from onis.report.metrics import check_schema

    check_schema({"profile": "quick", "backbone": "domain", "interval_method": "x", "seeds": {}, "intervals": {}, "episodes": {}, "paper": {},
                  **{s: {} for s in __import__("onis.report.metrics", fromlist=["SECTIONS"]).SECTIONS},
                  "ablations": metrics})   # metrics.json's schema holds the table
    assert write_long_horizon([], VARIANTS) == ("", {})


# --------------------------------------------------------------------------- labels in the instruction's order
def test_ordered_alignment_finds_where_each_known_skill_begins():
    from onis.skills.sequence import ordered

    rng = np.random.default_rng(0)
    truth = np.repeat(np.arange(4), [50, 100, 60, 90])
    score = rng.normal(0.0, 1.0, (len(truth), 4))
    score[np.arange(len(truth)), truth] += 1.5      # per step the argmax is right only ~70% of the time
    assert (score.argmax(1) == truth).mean() < 0.8
    out = ordered(score, 0.5)
    assert (out == truth).mean() > 0.97 and out[0] == 0 and np.all(np.diff(out) >= 0) and np.all(np.diff(out) <= 1)
    early = np.repeat(np.arange(2), [150, 150])      # an episode that stopped after its second skill
    score = rng.normal(0.0, 0.3, (300, 4))
    score[np.arange(300), early] += 1.0
    assert (ordered(score, 0.1) == early).mean() > 0.97
    assert LH_VARIANT.overrides["skills.s_onis.label_in_order"] is True
    assert LH_VARIANT.overrides["skills.s_onis.label_boundaries"] == "reward"
    pipe = Pipeline.from_params(PARAMS, profile="tiny", params_arg="params.yaml")
    lab = pipe.stage("label_skills_s_onis__long_horizon")
    assert pipe.params_hash(lab) != pipe.params_hash(pipe.stage("label_skills_s_onis"))   # the labeller reads it


# --------------------------------------------------------------------------- labels cut by the per-subtask reward
def test_reward_segments_end_at_the_rewarded_step():
    from onis.skills.sequence import reward_segments

    seg = reward_segments(10, [2, 6])
    assert seg.tolist() == [0, 0, 0, 1, 1, 1, 1, 2, 2, 2]
    assert reward_segments(4, []).tolist() == [0, 0, 0, 0]
    with pytest.raises(ValueError, match="strictly increasing"):
        reward_segments(10, [6, 2])


def test_reward_labels_follow_the_reward_and_name_each_run_once():
    """S-OnIS's labels with ``label_boundaries: reward``: a skill per reward segment, its order the
    instruction's where known, else the distinct skills that Phi_enc's mean scores favour -- even
    where the per-step argmax flickers to a skill used elsewhere."""
    from onis.skills.s_onis import SOnIS

    rng = np.random.default_rng(0)
    S, D = 5, 16
    z = np.linalg.qr(rng.normal(size=(D, D)))[0][:S]         # orthonormal skill embeddings
    enc = SOnIS(z_L=z, skill_names=[f"s{i}" for i in range(S)], instructions=[f"s{i}" for i in range(S)], H=4)
    truth = np.repeat([3, 0, 4, 1], [40, 30, 50, 20])
    b = np.cumsum([40, 30, 50, 20])[:3] - 1                  # the steps whose action completed subtasks 1..3
    phi = z[truth] + rng.normal(0.0, 0.25, (len(truth), D))
    phi[5:15] = z[0] + 0.8 * z[3]                            # stretches the video names wrongly ...
    phi[125:140] = z[4] + 0.6 * z[1]                         # ... the last run's mean favours the third run's skill
    assert (enc.scores(phi).argmax(1) != truth).sum() >= 10
    named = enc.encode_video_rewarded(phi, b)
    assert (named == truth).all()
    assert (enc.encode_video_rewarded(phi, b, order=[3, 0, 4, 1]) == truth).all()
    # an episode that stopped after two rewards: its tail is the third skill of the order
    assert enc.encode_video_rewarded(phi[:100], b[:2], order=[3, 0, 4, 1]).tolist() == truth[:100].tolist()


def test_the_chains_labels_are_cut_by_the_reward_in_the_pipeline(tiny_run):
    """The tiny run's long-horizon labels (``label_boundaries: reward`` with ``label_in_order``) are
    the true subtask of every train step, and switch right after each rewarded step; the 4-object
    chain's labels still come from the video (the paper's labelling)."""
    from onis.data.index import DatasetIndex
    from onis.skills.labels import read_labels

    repo, _, _ = tiny_run
    for variant, reward in (("results/variants/long_horizon", True), ("results", False)):
        labels, _, attrs = read_labels(str(repo / variant / "skills" / "labels_s_onis.h5"))
        names = json.loads(attrs["skill_names"])
        same = total = 0
        for ep in DatasetIndex(str(repo / variant / "data" / "index.json")):
            d = ep.load(["subtask_ids", "skill_boundaries"])
            truth = np.array([names.index(s) for s in ep.subtasks])[d["subtask_ids"].astype(np.int64)]
            z = labels[(ep.config_id, ep.key)]["skill"]
            same, total = same + int((z == truth).sum()), total + len(z)
            if reward:
                switches = np.flatnonzero(z[1:] != z[:-1])
                assert set(switches.tolist()) <= set(d["skill_boundaries"].tolist())
        assert (same == total) is reward, (variant, same, total)
