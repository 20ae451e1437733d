"""The long-horizon scene (onis/envs/long_horizon.py): 10 objects, K up to 10."""
import numpy as np
import pytest

from onis.envs import MultiStageMetaWorld
from onis.envs.experts import run_expert
from onis.envs.multistage import BLOCK_DIM, EXTRA_BLOCK_OBJECTS, SLOTS, _block_index
from onis.envs.objects import OBJECTS, SCENES


def _run(env, seed):
    obs, infos = run_expert(env, seed)
    return obs, infos[-1]


def test_scene_builds_with_ten_objects():
    lay = SCENES["long_horizon"]
    objs = lay["objects"]
    assert len(objs) == 10 and len(set(objs)) == 10 and "door" not in objs
    env = MultiStageMetaWorld(scene="long_horizon", subtasks=[OBJECTS[o].subtask for o in objs])
    assert env.K == 10 and env.objects == tuple(objs)
    n_blocks = 2 * len(SLOTS) + len(EXTRA_BLOCK_OBJECTS)
    assert n_blocks == 1 + max(_block_index(o) for o in objs)
    assert env.state_dim == 4 + BLOCK_DIM * n_blocks
    assert env.max_steps == 10 * lay["max_steps_per_subtask"]
    obs, info = env.reset(seed=0)
    assert obs.shape == (env.state_dim,)
    for o in objs:   # every present object has its block marked present
        assert obs[4 + BLOCK_DIM * _block_index(o) + 15] == 1.0
    assert not any(s.success_fn(env) for s in env.specs)   # nothing is done at the start


def test_expert_completes_three_subtasks():
    subs = ("open faucet", "push button", "turn dial")
    env = MultiStageMetaWorld(scene="long_horizon", subtasks=subs, seed=0)
    _, info = _run(env, seed=0)
    assert info["success"] and info["n_completed"] == 3
    assert env.t < 3 * SCENES["long_horizon"]["max_steps_per_subtask"]


def test_standard_scene_unchanged():
    env = MultiStageMetaWorld()
    assert env.objects == ("puck", "drawer", "button", "door") and env.state_dim == 140
    assert env.max_steps == 4 * 150


def test_explicit_step_budget_wins():
    env = MultiStageMetaWorld(scene="long_horizon", subtasks=["turn dial"], max_steps_per_subtask=50)
    assert env.max_steps == 50
    with pytest.raises(ValueError):
        MultiStageMetaWorld(scene="long_horizon", subtasks=["open door"])
