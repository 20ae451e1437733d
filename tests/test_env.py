"""Behaviour of the multi-stage Meta-world environment."""
from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

from onis.envs import (ACTION_DIM, DEFAULT_SUBTASKS, ENV_ID, EVAL_TASK_IDS, STATE_DIM, TASKS,
                       TRAIN_M_VALUES, TRAIN_TASK_IDS, DynamicsParams, Expert, MultiStageMetaWorld,
                       sample_eval_dynamics, state_layout, training_configs)
from onis.envs.dynamics import WProcess
from onis.envs.experts import run_expert


def rollout(env, seed):
    return run_expert(env, seed)[1]


@pytest.mark.parametrize("subtask", DEFAULT_SUBTASKS)
def test_expert_solves_each_subtask_alone(subtask):
    env = MultiStageMetaWorld(subtasks=[subtask], dynamics=DynamicsParams(m=0.2))
    for seed in range(2):
        info = rollout(env, seed)[-1]
        assert info["success"] and info["n_completed"] == 1, (subtask, seed, info)


def test_four_stage_task_completes_and_counts_in_order():
    env = MultiStageMetaWorld(subtasks=TASKS[5], dynamics=DynamicsParams(m=-0.3))
    infos = rollout(env, seed=3)
    counts = [i["n_completed"] for i in infos]
    assert counts[-1] == 4 and infos[-1]["success"]
    assert all(b - a in (0, 1) for a, b in zip(counts, counts[1:]))      # one stage at a time
    assert all(i["subtask_success"].sum() == i["n_completed"] for i in infos)


def test_out_of_order_subtask_does_not_count():
    # task: push button, then slide puck.  Doing the puck first must not count, and the
    # puck (now latched in its goal) counts neither when the button is pressed afterwards.
    env = MultiStageMetaWorld(subtasks=["push button", "slide puck"])
    solo = MultiStageMetaWorld(subtasks=["slide puck", "push button"])   # same scene, other order
    expert = Expert(solo)
    obs, info = env.reset(seed=0)
    obs_s, info_s = solo.reset(seed=0)
    # drive the first env with the expert of the other order (same seed => same layout)
    while True:
        a = expert.act(obs_s, info_s)
        obs_s, _, term_s, _, info_s = solo.step(a)
        obs, _, term, trunc, info = env.step(a)
        if term_s or term or trunc:
            break
    assert info_s["success"]                       # the other order was executed fully
    assert info["n_completed"] == 1                # only the button (in order) counted
    assert not info["subtask_success"][1]


def test_w_follows_the_nonstationarity_equation():
    p = DynamicsParams(m=0.1, b=1.5, l=0.05)
    seq = []
    proc = WProcess(p, np.random.default_rng(7))
    for _ in range(50):
        seq.append(proc.advance())
    # recompute by hand from the same draws
    rng = np.random.default_rng(7)
    w = [0.05]
    for _ in range(49):
        rho = w[-1] + 0.75 * math.pi * rng.standard_normal()
        w.append(0.1 + 0.25 * 1.5 * math.sin(rho))
    np.testing.assert_allclose(seq, w, rtol=0, atol=1e-12)
    # same seed, same sequence; stationary b = 0 gives constant m
    proc2 = WProcess(p, np.random.default_rng(7))
    assert [proc2.advance() for _ in range(50)] == seq
    const = WProcess(DynamicsParams(m=-0.25), np.random.default_rng(1))
    assert {const.advance() for _ in range(20)} == {-0.25}


def test_env_dynamics_seeded_and_applied():
    dyn = DynamicsParams(m=0.2, b=1.8)
    env = MultiStageMetaWorld(subtasks=["push button"], dynamics=dyn)
    a = np.zeros(ACTION_DIM, dtype=np.float32)
    runs = []
    for _ in range(2):
        env.reset(seed=11)
        ws, hands = [], []
        for _ in range(20):
            obs, _, _, _, info = env.step(a)
            ws.append(info["w_applied"])
            hands.append(obs[:3].copy())
        runs.append((ws, np.array(hands)))
    assert runs[0][0] == runs[1][0]
    np.testing.assert_allclose(runs[0][1], runs[1][1])
    assert np.std(runs[0][0]) > 0.05                     # time-varying
    # a zero action moves the hand along +w: the offset is really executed
    env = MultiStageMetaWorld(subtasks=["push button"], dynamics=DynamicsParams(m=0.4))
    obs0, _ = env.reset(seed=0)
    for _ in range(30):
        obs, *_ = env.step(a)
    assert np.all(obs[:3] - obs0[:3] > 0.02)


def test_expert_compensates_time_varying_dynamics():
    rng = np.random.default_rng(0)
    env = MultiStageMetaWorld(subtasks=TASKS[EVAL_TASK_IDS[0]])
    expert = Expert(env)
    obs, info = env.reset(seed=5, options={"dynamics": sample_eval_dynamics("high", rng)})
    while True:
        obs, _, term, trunc, info = env.step(expert.act(obs, info))
        if term or trunc:
            break
    assert info["success"]


@pytest.mark.parametrize("subtasks, objects", [
    (TASKS[EVAL_TASK_IDS[0]], None),
    (TASKS[TRAIN_TASK_IDS[3]], None),
    (["close box", "push button"], ("box", "drawer", "button", "door")),
    (["insert stick", "close drawer"], ("puck", "drawer", "button", "stick")),
])
def test_expert_is_a_function_of_obs_subtask_and_w(subtasks, objects):
    """a fresh expert gives the running expert's action at every step of an
    episode (no latched phase or counter), so a Markov policy can imitate it."""
    kw = {"objects": objects} if objects else {}
    env = MultiStageMetaWorld(subtasks=list(subtasks), **kw)
    expert = Expert(env)
    obs, info = env.reset(seed=2, options={"dynamics": sample_eval_dynamics("high", np.random.default_rng(1))})
    steps = 0
    while True:
        a = expert.act(obs, info)
        assert np.array_equal(a, Expert(env).act(obs, info)), (steps, info["stage"])
        obs, _, term, trunc, info = env.step(a)
        steps += 1
        if term or trunc:
            break
    assert info["success"], info


def test_frame_shape_and_not_blank():
    env = MultiStageMetaWorld(subtasks=TASKS[0], render_size=64)
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (64, 64, 3) and frame.dtype == np.uint8
    assert frame.std() > 20 and len(np.unique(frame.reshape(-1, 3), axis=0)) > 100
    env2 = MultiStageMetaWorld(subtasks=TASKS[0], render_size=96, camera="top")
    env2.reset(seed=0)
    assert env2.render().shape == (96, 96, 3)


def test_state_layout_matches_docs():
    env = MultiStageMetaWorld(subtasks=TASKS[0], jitter=0.0)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (STATE_DIM,) == (140,)
    lay = state_layout()
    np.testing.assert_allclose(obs[lay["hand_pos"]], env.data.body("hand").xpos)
    assert 0.0 <= obs[lay["gripper"]][0] <= 1.0
    for obj in ("puck", "drawer", "button", "door"):
        assert obs[lay[f"{obj}.present"]][0] == 1.0
        spec = env.specs[env.objects.index(obj)]
        np.testing.assert_allclose(obs[lay[f"{obj}.pos"]], spec.pos_fn(env))
        np.testing.assert_allclose(obs[lay[f"{obj}.goal"]], spec.goal_fn(env))
    for obj in ("box", "handle", "lever", "stick"):
        assert not obs[lay[f"{obj}.pos"].start:lay[f"{obj}.present"].stop].any()
    np.testing.assert_allclose(obs[lay["drawer.qpos"]], -0.15)          # drawer starts open


def test_tasks_split_and_configs():
    assert len(TASKS) == 24 and len(set(TASKS)) == 24
    assert len(TRAIN_TASK_IDS) == 16 and len(EVAL_TASK_IDS) == 8
    assert not set(TRAIN_TASK_IDS) & set(EVAL_TASK_IDS)
    cfgs = training_configs()
    assert len(cfgs) == 13 and [c.m for c in cfgs] == list(TRAIN_M_VALUES)
    assert all(c.b == 0 and c.w0 == c.m for c in cfgs)
    assert TRAIN_M_VALUES[0] == -0.3 and TRAIN_M_VALUES[-1] == 0.3


@pytest.mark.parametrize("level,lo,hi", [("stationary", 0, 0), ("low", 1, 4 / 3), ("medium", 4 / 3, 5 / 3),
                                         ("high", 5 / 3, 2)])
def test_eval_levels(level, lo, hi):
    rng = np.random.default_rng(0)
    for _ in range(50):
        d = sample_eval_dynamics(level, rng)
        assert lo <= d.b <= hi and -0.45 <= d.m <= 0.45


def test_jitter_is_seeded():
    env = MultiStageMetaWorld(subtasks=TASKS[0])
    a, _ = env.reset(seed=1)
    b, _ = env.reset(seed=2)
    c, _ = env.reset(seed=1)
    np.testing.assert_array_equal(a, c)
    assert not np.allclose(a, b)


def test_cached_scene_compile_changes_no_trajectory(monkeypatch):
    """Envs share one compiled model per scene XML (each gets its own copy): an episode is the
    same, bit for bit, as with a freshly compiled model, and a change to one env's model (a
    visual shift) reaches no other env."""
    from onis.envs import scene

    def states(env):
        expert, (obs, info) = Expert(env), env.reset(seed=4)
        out, done = [obs], False
        while not done:
            obs, _, term, trunc, info = env.step(expert.act(obs, info))
            out.append(obs)
            done = term or trunc
        return np.stack(out)

    dyn = DynamicsParams(m=0.25, b=1.5)
    cached = [MultiStageMetaWorld(subtasks=TASKS[3], dynamics=dyn) for _ in range(2)]
    monkeypatch.setattr(scene, "_compiled", scene._compiled.__wrapped__)      # compile every time
    fresh = MultiStageMetaWorld(subtasks=TASKS[3], dynamics=dyn)
    assert cached[0].model is not cached[1].model
    ref = states(fresh)
    for env in cached:
        np.testing.assert_array_equal(states(env), ref)
    cached[0].model.geom_rgba[:] = 0.5
    assert not np.allclose(cached[1].model.geom_rgba, 0.5)


def test_gymnasium_registration():
    env = gym.make(ENV_ID, subtasks=["open door"], render_size=32)
    obs, info = env.reset(seed=0)
    assert obs.shape == (140,) and "n_completed" in info
    env.close()


@pytest.mark.parametrize("kwargs,match", [
    ({"subtasks": ["fly away"]}, r"unknown subtask 'fly away'; valid subtasks: \["),
    ({"objects": ("puck", "drawer", "button", "window")}, r"slot 3 holds one of \['door', 'stick'\]"),
    ({"subtasks": ["open door", "open door"]}, r"same slot|appears twice"),
    ({"subtasks": []}, r"K = 0 subtasks out of range \[1, 4\]"),
    ({"subtasks": list(DEFAULT_SUBTASKS) + ["slide puck"]}, r"K = 5 subtasks out of range|same slot"),
    ({"camera": "corner"}, r"unknown camera 'corner'; valid cameras: \['scene', 'top', 'front'\]"),
    ({"render_size": 8}, r"render_size = 8 out of range"),
    ({"scene": "kitchen"}, r"unknown scene 'kitchen'; valid scenes"),
    ({"w_scale": 2.0}, r"w_scale = 2.0 out of range"),
])
def test_bad_construction_fails_clearly(kwargs, match):
    with pytest.raises(ValueError, match=match):
        MultiStageMetaWorld(**kwargs)


@pytest.mark.parametrize("kwargs,match", [
    ({"m": 1.5}, r"m = 1.5 out of range"),
    ({"m": 0.0, "b": -1.0}, r"b = -1.0 out of range \[0.0, 2.0\]"),
    ({"m": 0.0, "b": 3.0}, r"b = 3.0 out of range"),
    ({"m": float("nan")}, r"m = nan out of range"),
])
def test_bad_dynamics_fail_clearly(kwargs, match):
    with pytest.raises(ValueError, match=match):
        DynamicsParams(**kwargs)


def test_unknown_level_names_choices():
    with pytest.raises(ValueError, match=r"unknown dynamics level 'extreme'; choose one of \['stationary'"):
        sample_eval_dynamics("extreme", np.random.default_rng(0))


def test_params_defaults_match_env_constants():
    # params.yaml is what the pipeline passes; it must say what the env documents
    from onis.config import load_config
    from onis.envs import EVAL_M_RANGE, LEVEL_B_RANGES

    cfg = load_config("params.yaml", profile="paper")
    assert list(cfg.dynamics.train_m) == list(TRAIN_M_VALUES)
    assert tuple(cfg.dynamics.eval_m) == EVAL_M_RANGE
    for level, (lo, hi) in LEVEL_B_RANGES.items():
        assert np.allclose(getattr(cfg.dynamics.levels, level), (lo, hi), atol=1e-3), level
    import inspect

    defaults = inspect.signature(MultiStageMetaWorld).parameters
    from onis.envs.multistage import MAX_STEPS_PER_SUBTASK

    for key in ("w_scale", "jitter", "max_steps_per_subtask", "camera"):
        default = defaults[key].default
        if key == "max_steps_per_subtask" and default is None:   # None: the scene's budget, else this
            default = MAX_STEPS_PER_SUBTASK
        assert getattr(cfg.env, key) == default, key


def test_rendering_then_torch_training_does_not_crash(tmp_path):
    # llvmpipe and triton (torch's CUDA builds) each bring an LLVM: triton imported after a
    # GL context segfaulted; the env preloads it (multistage._preload_llvm_users)
    import subprocess
    import sys

    code = ("from onis.envs import MultiStageMetaWorld\n"
            "e = MultiStageMetaWorld(render_size=32); e.reset(seed=0); e.render()\n"
            "import torch\n"
            "opt = torch.optim.Adam(torch.nn.Linear(2, 2).parameters())\n"
            "print('ok')\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and r.stdout.strip().endswith("ok"), r.stderr[-2000:]


@pytest.mark.parametrize("scene", ["standard", "long_horizon"])
def test_seen_tasks_start_every_first_subtask_before_repeating_one(scene):
    from onis.constants import task_set

    ts = task_set(scene)
    firsts = {ts.tasks[i][0] for i in ts.train_ids}
    for n in (1, 2, len(firsts), 8, len(ts.train_ids)):
        seen = ts.seen_tasks(n)
        assert len(seen) == min(n, len(ts.train_ids)) and len(set(seen)) == len(seen)
        assert set(seen) <= set(ts.train_ids)
        head = [ts.tasks[i][0] for i in seen[: len(firsts)]]
        assert len(set(head)) == len(head)          # no first subtask twice before all have come
    assert {ts.tasks[i][0] for i in ts.seen_tasks(len(firsts))} == firsts
    if scene == "standard":
        assert ts.seen_tasks(8) == [0, 7, 12, 18, 2, 9, 15, 19]
