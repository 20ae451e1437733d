"""The objects of the multi-stage scene: placement, state, success checks and scripted skills.

Each object corresponds to one Meta-world task; its subtask success check is re-implemented
from that task's ``evaluate_state`` (formula and threshold), since the task classes hard-code
qpos indices of their single-object scenes.  Its scripted skill is the task's policy from
``metaworld.policies`` (the same way points, gains and gripper efforts), written against our
scene's names.

Layout (world frame, metres; the arm stands at the origin and reaches |x| <= 0.5,
y in 0.4..0.95): the door safe stands on the left and swings open to the left, the puck
slides into its goal in the centre, the drawer stands on the right with the button box on
top of it (the button is pressed above the drawer, the drawer is closed beneath the
button).  With this layout all 24 orders of the four default subtasks are feasible.
"""
from __future__ import annotations

import numpy as np

from onis.constants import DEFAULT_OBJECTS, SCENE_SUBTASKS, SCENES as _SCENE_NAMES, SUBTASK_OBJECTS, subtask_of

from .long_horizon import LONG_HORIZON_OBJECTS, LONG_HORIZON_SCENES
from .object_spec import SLOTS, ObjectSpec, body_quat, geom_quat, site_pos  # noqa: F401  (SLOTS re-exported)
from .objects_extra import EXTRA_OBJECTS, EXTRA_SCENES
from .scene import BodyPart

__all__ = ["ObjectSpec", "OBJECTS", "SLOTS", "SCENES"]


# --------------------------------------------------------------------------------------
# puck (Meta-world plate-slide-v3)
def _puck_pos(env):
    return env.geom("puck").xpos.copy()


def _puck_goal(env):
    return env.body("puck_goal").xpos.copy()


def _puck_success(env):
    # SawyerPlateSlideEnvV3.evaluate_state: obj_to_target <= 0.07
    return float(np.linalg.norm(_puck_pos(env) - _puck_goal(env))) <= 0.07


def _puck_skill(env, hand):
    # SawyerPlateSlideV3Policy._desired_pos; shelf_x = goal x
    pos_puck = _puck_pos(env) + np.array([0.0, -0.055, 0.03])
    aligned = np.linalg.norm(hand[:2] - pos_puck[:2]) <= 0.03
    if not aligned:
        return pos_puck + np.array([0.0, 0.0, 0.1])
    if abs(hand[2] - pos_puck[2]) > 0.04:
        return pos_puck
    return np.array([_puck_goal(env)[0], 0.9 + env.offsets["puck_goal"][1], pos_puck[2]])


# --------------------------------------------------------------------------------------
# drawer (Meta-world drawer-close-v3)
def _drawer_pos(env):
    return env.body("drawer_link").xpos.copy() + np.array([0.0, -0.16, 0.05])


def _drawer_goal(env):
    return env.model_body("drawer").pos.copy() + np.array([0.0, -0.16, 0.09])


def _drawer_success(env):
    # SawyerDrawerCloseEnvV3: target_to_obj <= self.TARGET_RADIUS + 0.015, and self.TARGET_RADIUS
    # resolves to SawyerXYZEnv's 0.05 (the class sets _TARGET_RADIUS = 0.04, which nothing reads)
    return float(np.linalg.norm(_drawer_pos(env) - _drawer_goal(env))) <= 0.065


def _drawer_skill(env, hand):
    # SawyerDrawerCloseV3Policy._desired_pos
    pos_drwr = _drawer_pos(env) + np.array([0.0, 0.0, -0.02])
    if hand[1] > pos_drwr[1]:
        if hand[2] < pos_drwr[2] + 0.23:
            return np.array([hand[0], hand[1], pos_drwr[2] + 0.5])
        return pos_drwr + np.array([0.0, -0.075, 0.23])
    if abs(hand[2] - pos_drwr[2]) > 0.04:
        return pos_drwr + np.array([0.0, -0.075, 0.0])
    return pos_drwr


# --------------------------------------------------------------------------------------
# button (Meta-world button-press-v3)
def _button_pos(env):
    return env.body("button").xpos.copy() + np.array([0.0, -0.193, 0.0])


def _button_goal(env):
    return site_pos(env, "hole")


def _button_success(env):
    # SawyerButtonPressEnvV3: obj_to_target = |target_y - obj_y| <= 0.02
    return abs(_button_goal(env)[1] - _button_pos(env)[1]) <= 0.02


def _button_skill(env, hand):
    # SawyerButtonPressV3Policy._desired_pos
    pos_button = _button_pos(env) + np.array([0.0, 0.0, -0.07])
    if not np.all(np.isclose(hand[[0, 2]], pos_button[[0, 2]], atol=0.02)):
        pos_button[1] = hand[1] - 0.1
        return pos_button
    pos_button[1] += 0.02
    return pos_button


# --------------------------------------------------------------------------------------
# door (Meta-world door-open-v3)
def _door_pos(env):
    return env.geom("handle").xpos.copy()


def _door_goal(env):
    return env.model_body("door").pos.copy() + np.array([-0.3, -0.45, 0.0])


def _door_success(env):
    # SawyerDoorEnvV3.evaluate_state: |handle_x - target_x| <= 0.08
    return abs(_door_pos(env)[0] - _door_goal(env)[0]) <= 0.08


def _door_skill(env, hand):
    # SawyerDoorOpenV3Policy._desired_pos
    pos_door = _door_pos(env)
    pos_door[0] -= 0.05
    if np.linalg.norm(hand[:2] - pos_door[:2]) > 0.12:
        return pos_door + np.array([0.06, 0.02, 0.2])
    if abs(hand[2] - pos_door[2]) > 0.04:
        return pos_door + np.array([0.06, 0.02, 0.0])
    return pos_door


_BUTTON_SITES = ('<site name="buttonStart" pos="0 -0.1935 0" size="0.005" rgba="0 0.8 0 0"/>'
                 '<site name="hole" pos="0 -0.1 0" size="0.005" rgba="0 0.8 0 0"/>')

OBJECTS: dict[str, ObjectSpec] = {
    "puck": ObjectSpec(
        name="puck", subtask=subtask_of("puck"), slot=0,
        parts=(BodyPart("puck_channel", "puck.xml", (0.10, 0.60, 0.015)),
               BodyPart("puck_goal", "puck_goal.xml", (0.10, 0.85, 0.0))),
        dependencies=("puck_goal_dependencies.xml",),
        renames={"goal_slidex": "puck_slidex", "goal_slidey": "puck_slidey"},
        joint="puck_slidey", gripper=-1.0, gain=10.0, approach=(0.0, -0.12, 0.12),
        pos_fn=_puck_pos, quat_fn=geom_quat("puck"), goal_fn=_puck_goal,
        success_fn=_puck_success, skill_fn=_puck_skill,
    ),
    "drawer": ObjectSpec(
        name="drawer", subtask=subtask_of("drawer"), slot=1,
        parts=(BodyPart("drawer", "drawer.xml", (0.36, 0.85, 0.0)),),
        dependencies=("drawer_dependencies.xml",),
        renames={"goal_slidey": "drawer_slidey", "objGeom": "drawer_handle"},
        joint="drawer_slidey", init_joint=-0.15, gripper=1.0, gain=25.0, approach=(0.0, -0.48, 0.12),
        pos_fn=_drawer_pos, quat_fn=lambda env: np.zeros(4), goal_fn=_drawer_goal,
        success_fn=_drawer_success, skill_fn=_drawer_skill,
    ),
    "button": ObjectSpec(
        name="button", subtask=subtask_of("button"), slot=2,
        parts=(BodyPart("buttonbox_root", "buttonbox.xml", (0.36, 0.95, 0.30), extra=_BUTTON_SITES),),
        dependencies=("buttonbox_dependencies.xml",),
        joint="btnbox_joint", gripper=0.0, gain=25.0, approach=(0.0, -0.32, -0.07),
        pos_fn=_button_pos, quat_fn=body_quat("button"), goal_fn=_button_goal,
        success_fn=_button_success, skill_fn=_button_skill,
    ),
    "door": ObjectSpec(
        name="door", subtask=subtask_of("door"), slot=3,
        parts=(BodyPart("door", "doorlockB.xml", (-0.25, 0.90, 0.15)),),
        dependencies=("doorlock_dependencies.xml",),
        joint="doorjoint", gripper=1.0, gain=25.0, approach=(0.2, -0.32, 0.2),
        pos_fn=_door_pos, quat_fn=geom_quat("handle"), goal_fn=_door_goal,
        success_fn=_door_success, skill_fn=_door_skill,
    ),
}

# scenes: which objects stand on the table, and per-object shifts of the standard placement
SCENES: dict[str, dict] = {
    "standard": {"objects": DEFAULT_OBJECTS, "shift": {}},
}

# the registry: the alternative slot objects (objects_extra.py) and the long-horizon scene's
# objects (long_horizon.py) join the four standard ones, in onis.constants' order
OBJECTS.update(EXTRA_OBJECTS)
SCENES.update(EXTRA_SCENES)
OBJECTS.update(LONG_HORIZON_OBJECTS)
SCENES.update(LONG_HORIZON_SCENES)
if {spec.subtask: name for name, spec in OBJECTS.items()} != SUBTASK_OBJECTS or \
        list(OBJECTS) != list(SUBTASK_OBJECTS.values()):  # pragma: no cover - a programming error
    raise RuntimeError("onis.envs.objects: the object registry does not match onis.constants.SUBTASK_OBJECTS")
if tuple(SCENES) != _SCENE_NAMES or any(tuple(OBJECTS[o].subtask for o in SCENES[n]["objects"]) != SCENE_SUBTASKS[n]
                                        for n in SCENES):  # pragma: no cover - a programming error
    raise RuntimeError("onis.envs.objects: the scenes do not match onis.constants.SCENES / SCENE_SUBTASKS")
