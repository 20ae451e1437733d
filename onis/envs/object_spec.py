"""The pieces every object module of the scene shares: :class:`ObjectSpec`, the slot
layout and the MuJoCo read-outs (site position, geom / body orientation).

``objects.py`` (the four standard objects and the registry), ``objects_extra.py`` (the
alternative slot objects) and ``long_horizon.py`` (the long-horizon objects) import from
here and never from each other's modules, so the object modules form no import cycle.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from .scene import BodyPart

__all__ = ["ObjectSpec", "SLOTS", "site_pos", "geom_quat", "body_quat"]


def site_pos(env, name):
    return env.site(name).xpos.copy()


@dataclass(frozen=True)
class ObjectSpec:
    """One object of the scene.

    parts: root bodies (positions jitter together as one object).
    joint: the object's articulated joint (its qpos is part of the state).
    """

    name: str
    subtask: str
    slot: int
    parts: tuple[BodyPart, ...]
    dependencies: tuple[str, ...]
    renames: dict = field(default_factory=dict)
    joint: str = ""
    gripper: float = 0.0                 # grab effort of the scripted skill
    gain: float = 25.0                   # p of the scripted skill's move()
    approach: tuple[float, float, float] = (0.0, -0.25, 0.1)   # way point, relative to the root
    # callables filled below
    init_joint: float = 0.0
    pos_fn: Callable | None = None       # env -> main object position (as Meta-world's obs)
    quat_fn: Callable | None = None
    goal_fn: Callable | None = None      # env -> goal position
    success_fn: Callable | None = None   # env -> bool
    skill_fn: Callable | None = None     # (env, hand_pos) -> desired hand position
    gripper_fn: Callable | None = None   # (env, hand_pos) -> grab effort; None: the constant `gripper`
    release: bool = False                # the skill carries the object: open the gripper before retreating

    @property
    def root(self) -> str:
        return self.parts[0].name


def geom_quat(name):
    def fn(env):
        q = np.zeros(4)
        import mujoco

        mujoco.mju_mat2Quat(q, env.geom(name).xmat)
        return q

    return fn


def body_quat(name):
    return lambda env: env.body(name).xquat.copy()


# the four object slots and the objects each may hold (docs/method.md, section 1)
SLOTS: tuple[tuple[str, ...], ...] = (("box", "puck"), ("handle", "drawer"), ("button", "lever"),
                                      ("door", "stick"))
