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


def test_drawer_close_success_is_meta_worlds():
    """SawyerDrawerCloseEnvV3 counts target_to_obj <= TARGET_RADIUS + 0.015 with TARGET_RADIUS the
    base class's 0.05 (its own _TARGET_RADIUS = 0.04 is never read): 0.065, i.e. the drawer within
    ~3 cm of closed -- not 0.055 (~1 cm)."""
    import mujoco

    from onis.envs.objects import _drawer_goal, _drawer_pos, _drawer_success

    env = MultiStageMetaWorld(subtasks=["close drawer"])
    env.reset(seed=0)
    adr = env._jnt["drawer"].qposadr[0]
    for q, want in ((-0.01, True), (-0.025, True), (-0.03, True), (-0.035, False), (-0.15, False)):
        env.data.qpos[adr] = q
        mujoco.mj_forward(env.model, env.data)
        d = float(np.linalg.norm(_drawer_pos(env) - _drawer_goal(env)))
        assert _drawer_success(env) == want == (d <= 0.065), (q, d)


def test_success_is_checked_on_the_forwarded_state():
    """As Meta-world's step: mj_forward after mj_step, so the observation and the success checks
    read the kinematics of the new state (the hand's xpos equals a fresh forward pass)."""
    import mujoco

    env = MultiStageMetaWorld(subtasks=["push button"])
    env.reset(seed=0)
    for _ in range(3):
        obs, *_ = env.step(np.array([0.5, 0.5, -0.5, 1.0]))
    d = mujoco.MjData(env.model)
    d.qpos[:], d.qvel[:], d.mocap_pos[:], d.mocap_quat[:] = env.data.qpos, env.data.qvel, env.data.mocap_pos, env.data.mocap_quat
    mujoco.mj_forward(env.model, d)
    np.testing.assert_allclose(obs[:3], d.body("hand").xpos, atol=1e-9)
