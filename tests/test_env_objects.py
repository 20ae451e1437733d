"""Alternative slot objects (box, handle, lever, stick): each subtask's expert solves it alone,
combinations that cannot stand together are refused, default layout unchanged.  Offline, fast."""
from __future__ import annotations

import numpy as np
import pytest

from onis.envs import MultiStageMetaWorld
from onis.envs.experts import run_expert
from onis.envs.objects import OBJECTS, SCENES
from onis.envs.objects_extra import INCOMPATIBLE, compatible_choices

DEFAULTS = ("puck", "drawer", "button", "door")
ALTERNATES = {"box": 0, "handle": 1, "lever": 2, "stick": 3}


def _with(obj: str) -> tuple[str, ...]:
    objs = list(DEFAULTS)
    objs[ALTERNATES[obj]] = obj
    return tuple(objs)


def _run(env, seed):
    obs, infos = run_expert(env, seed)
    return infos[-1]


@pytest.mark.parametrize("obj", sorted(ALTERNATES))
def test_alternate_subtask_solved_alone(obj):
    spec = OBJECTS[obj]
    env = MultiStageMetaWorld(subtasks=[spec.subtask], objects=_with(obj))
    info = _run(env, seed=0)
    assert info["success"], f"expert failed {spec.subtask!r} alone"
    assert env.state_dim == 140
    obs = env._obs()
    from onis.envs.multistage import _block_index

    b = 4 + 17 * _block_index(obj)
    assert obs[b + 15] == 1.0                       # present flag of the alternate's block


def test_alternate_with_default_two_stage():
    env = MultiStageMetaWorld(subtasks=["close box", "push button"], objects=_with("box"))
    info = _run(env, seed=1)
    assert info["n_completed"] == 2


def test_incompatible_combination_refused():
    combo = sorted(next(iter(INCOMPATIBLE)))
    objs = list(DEFAULTS)
    for o in combo:
        objs[ALTERNATES[o]] = o
    with pytest.raises(ValueError, match="cannot stand together.*compatible choices"):
        MultiStageMetaWorld(subtasks=[OBJECTS[combo[0]].subtask], objects=objs)
    assert tuple(DEFAULTS) in compatible_choices(DEFAULTS)


def test_unknown_and_wrong_slot_refused():
    with pytest.raises(ValueError, match="slot 0"):
        MultiStageMetaWorld(subtasks=["slide puck"], objects=("lever", "drawer", "button", "door"))


@pytest.mark.skipif("long_horizon" not in SCENES, reason="long-horizon scene not registered yet")
def test_long_horizon_scene():
    objs = SCENES["long_horizon"]["objects"]
    assert len(objs) == 10
    subs = [OBJECTS[o].subtask for o in objs[:3]]
    env = MultiStageMetaWorld(scene="long_horizon", subtasks=subs)
    assert env.state_dim == 4 + 17 * max(8, env.state_dim and (env.state_dim - 4) // 17)
    info = _run(env, seed=0)
    assert info["n_completed"] == 3
