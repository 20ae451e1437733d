"""Alternative slot objects and the long-horizon objects of the multi-stage scene.

Like :mod:`onis.envs.objects`: parts are root bodies of the ``metaworld`` package's
``assets/objects/assets/*.xml`` files, success checks re-implement the Meta-world task's
``evaluate_state`` formula and threshold, and skills are the task's scripted policy
(``metaworld/policies``) written against our scene's names.

Slot alternatives (docs/method.md, section 1):

* slot 0 ``box``    -- "close box"    (box-close-v3): pick the lid up and put it on the box,
* slot 1 ``handle`` -- "press handle" (handle-press-v3),
* slot 2 ``lever``  -- "pull lever"   (lever-pull-v3),
* slot 3 ``stick``  -- "insert stick" (peg-insert-side-v3 with the stick as the peg).

Meta-world has no task named "insert stick".  Its stick tasks (stick-push/-pull) use the stick
to push or pull a thermos; the only insertion task is peg-insert-side, whose peg is defined
inline in the task's own XML (no object file).  We therefore use peg-insert-side-v3 -- its
hole box (``peg_block.xml``), its success formula ``||(head - target) * (1, 2, 2)|| <= 0.07``
and its scripted policy -- with Meta-world's stick (``stick.xml``, the stick of stick-push)
as the peg; the stick's end (site ``stick_end``) plays the peg head.

Simplifications (documented, deliberate): the two loose objects (the box lid and the stick)
move on three slide joints (x, y, z) instead of a free joint, i.e. they stay upright and
cannot tumble.  The environment's per-episode jitter moves an object's root bodies, which a
free joint would ignore; with slide joints the jitter applies unchanged.

Compatibility: see :data:`INCOMPATIBLE` (checked at construction by
:func:`check_compatible`).
"""
from __future__ import annotations

import numpy as np

from onis.constants import subtask_of

from .object_spec import SLOTS, ObjectSpec, body_quat, geom_quat, site_pos
from .scene import BodyPart

__all__ = ["EXTRA_OBJECTS", "EXTRA_SCENES", "INCOMPATIBLE", "STACK_SHIFTS", "check_compatible",
           "compatible_choices", "placement_shifts"]


def _slides(prefix: str, damping: float = 0.05) -> str:
    return "".join(f'<joint name="{prefix}_{ax}" type="slide" axis="{v}" limited="false" damping="{damping}"/>'
                   for ax, v in (("x", "1 0 0"), ("y", "0 1 0"), ("z", "0 0 1")))


# --------------------------------------------------------------------------------------
# box (Meta-world box-close-v3): lid ``top_link`` (boxtop.xml), box ``boxbin`` (box.xml)
_LID_Z = 0.133   # box-close-v3 goal height (goal_low/high z)


def _box_pos(env):
    return env.body("top_link").xpos.copy()           # get_body_com("top_link") (= body frame origin)


def _box_goal(env):
    p = env.model_body("boxbin").pos
    return np.array([p[0], p[1], _LID_Z])


def _box_success(env):
    # SawyerBoxCloseEnvV3.compute_reward: success = ||lid - target|| < 0.08
    return float(np.linalg.norm(_box_pos(env) - _box_goal(env))) < 0.08


def _box_skill(env, hand):
    # SawyerBoxCloseV3Policy._desired_pos
    pos_lid = _box_pos(env) + np.array([0.0, 0.0, 0.02])
    pos_box = np.array([*_box_goal(env)[:2], 0.15])
    if np.linalg.norm(hand[:2] - pos_lid[:2]) > 0.01:
        return np.array([*pos_lid[:2], 0.2])
    if abs(hand[2] - pos_lid[2]) > 0.05:
        return pos_lid
    if abs(hand[2] - pos_box[2]) > 0.04:
        return np.array([hand[0], hand[1], pos_box[2]])
    return pos_box


def _box_grip(env, hand):
    # SawyerBoxCloseV3Policy._grab_effort
    pos_lid = _box_pos(env) + np.array([0.0, 0.0, 0.02])
    if np.linalg.norm(hand[:2] - pos_lid[:2]) > 0.01 or abs(hand[2] - pos_lid[2]) > 0.13:
        return 0.5
    return 1.0


# --------------------------------------------------------------------------------------
# handle (Meta-world handle-press-v3)
def _handle_pos(env):
    return site_pos(env, "handleStart")


def _handle_goal(env):
    return site_pos(env, "goalPress")


def _handle_success(env):
    # SawyerHandlePressEnvV3: target_to_obj = |obj_z - target_z| <= TARGET_RADIUS (0.02)
    return abs(_handle_pos(env)[2] - _handle_goal(env)[2]) <= 0.02


def _handle_skill(env, hand):
    # SawyerHandlePressV3Policy._desired_pos
    pos_button = _handle_pos(env) + np.array([0.0, -0.02, 0.0])
    if np.linalg.norm(hand[:2] - pos_button[:2]) > 0.02:
        return pos_button + np.array([0.0, 0.0, 0.2])
    return pos_button + np.array([0.0, 0.0, -0.5])


_HANDLE_SITES = ('<site name="goalPress" pos="0 -0.216 0.075" size="0.005" rgba="1 1 1 0"/>'
                 '<site name="goalPull" pos="0 -0.216 0.172" size="0.005" rgba="0 0 0 0"/>')


# --------------------------------------------------------------------------------------
# lever (Meta-world lever-pull-v3)
_LEVER_RADIUS = 0.2


def _lever_pos(env):
    return site_pos(env, "leverStart")


def _lever_goal(env):
    # SawyerLeverPullEnvV3.reset_model: obj_init_pos + (0.12, 0, 0.25 + LEVER_RADIUS)
    return env.model_body("lever").pos.copy() + np.array([0.12, 0.0, 0.25 + _LEVER_RADIUS])


def _lever_success(env):
    # SawyerLeverPullEnvV3: lever_error = |(-qpos) - pi/2| <= pi/24
    angle = -float(env.joint("LeverAxis").qpos[0])
    return abs(angle - np.pi / 2) <= np.pi / 24


def _lever_skill(env, hand):
    # SawyerLeverPullV3Policy._desired_pos
    pos_lever = _lever_pos(env) + np.array([0.0, -0.055, 0.0])
    if np.linalg.norm(hand[:2] - pos_lever[:2]) > 0.02:
        return pos_lever + np.array([0.0, 0.0, -0.1])
    if abs(hand[2] - pos_lever[2]) > 0.02:
        return pos_lever
    return pos_lever + np.array([0.0, 0.08, 0.02])


# --------------------------------------------------------------------------------------
# stick (Meta-world peg-insert-side-v3, the stick as the peg)
def _stick_pos(env):
    # peg-insert-side-v3's obs: site pegGrasp, 0.03 behind the peg's centre (away from the
    # head) and 0.01 above it (0.005 below its top); ours: site stick_grasp, 0.03 behind the
    # stick's centre and 0.005 below its top
    return site_pos(env, "stick_grasp")


def _stick_goal(env):
    # SawyerPegInsertionSideEnvV3: target = box pos + (0.03, 0, 0.13) (box frame rotated by 90 deg)
    return env.model_body("pegblock").pos.copy() + np.array([0.03, 0.0, 0.13])


def _stick_success(env):
    # SawyerPegInsertionSideEnvV3: ||(peg_head - target) * (1, 2, 2)|| <= 0.07
    head = site_pos(env, "stick_end")
    return float(np.linalg.norm((head - _stick_goal(env)) * np.array([1.0, 2.0, 2.0]))) <= 0.07


def _stick_skill(env, hand):
    # SawyerPegInsertionSideV3Policy._desired_pos; Meta-world's hole x (-0.35) is an overshoot
    # of the target by 0.03..0.13: we overshoot the target by 0.08, and stage 0.25 (not 0.4)
    # in front of the hole so that the stick clears the neighbouring slot
    pos_peg = _stick_pos(env)
    goal = _stick_goal(env)
    pos_hole = np.array([goal[0] - 0.08, goal[1], 0.16])
    if np.linalg.norm(hand[:2] - pos_peg[:2]) > 0.04:
        return pos_peg + np.array([0.0, 0.0, 0.3])
    if abs(hand[2] - pos_peg[2]) > 0.025:
        return pos_peg
    if np.linalg.norm(pos_peg[1:] - pos_hole[1:]) > 0.03:
        return pos_hole + np.array([0.25, 0.0, 0.0])
    return pos_hole


def _stick_grip(env, hand):
    # SawyerPegInsertionSideV3Policy._grab_effort
    pos_peg = _stick_pos(env)
    if np.linalg.norm(hand[:2] - pos_peg[:2]) > 0.04 or abs(hand[2] - pos_peg[2]) > 0.15:
        return -1.0
    return 0.6


_STICK_SITES = '<site name="stick_grasp" pos="-0.03 0 0.015" size="0.005" rgba="0.8 0 0 0"/>'
_Q_Z90 = (0.7071068, 0.0, 0.0, 0.7071068)
_Q_Z180 = (0.0, 0.0, 0.0, 1.0)

EXTRA_OBJECTS: dict[str, ObjectSpec] = {
    "box": ObjectSpec(
        name="box", subtask=subtask_of("box"), slot=0,
        parts=(BodyPart("boxlid", "boxtop.xml", (0.08, 0.57, -0.059), extra=_slides("boxlid"), quat=_Q_Z90),
               BodyPart("boxbin", "box.xml", (0.10, 0.92, 0.0))),
        dependencies=("box_dependencies.xml",),
        renames={"box": "box_bin"},
        joint="boxlid_z", gripper=0.5, release=True, gripper_fn=_box_grip, gain=25.0, approach=(0.0, 0.0, 0.26),
        pos_fn=_box_pos, quat_fn=body_quat("top_link"), goal_fn=_box_goal,
        success_fn=_box_success, skill_fn=_box_skill,
    ),
    "handle": ObjectSpec(
        name="handle", subtask=subtask_of("handle"), slot=1,
        parts=(BodyPart("hdlprs_root", "handle_press.xml", (0.36, 0.88, 0.0), extra=_HANDLE_SITES,
                        subs=(('<joint type="slide" axis="0 0 1"', '<joint name="handle_slidez" type="slide" '
                                                                   'axis="0 0 1"'),)),),
        dependencies=("handle_press_dependencies.xml",),
        joint="handle_slidez", gripper=-1.0, gain=25.0, approach=(0.0, -0.236, 0.37),
        pos_fn=_handle_pos, quat_fn=lambda env: np.zeros(4), goal_fn=_handle_goal,
        success_fn=_handle_success, skill_fn=_handle_skill,
    ),
    "lever": ObjectSpec(
        name="lever", subtask=subtask_of("lever"), slot=2,
        parts=(BodyPart("lever", "lever.xml", (0.26, 0.75, 0.168)),),
        dependencies=("lever_dependencies.xml",),
        renames={"objGeom": "lever_handle"},
        joint="LeverAxis", gripper=1.0, gain=25.0, approach=(0.12, -0.255, 0.15),
        pos_fn=_lever_pos, quat_fn=geom_quat("lever_handle"), goal_fn=_lever_goal,
        success_fn=_lever_success, skill_fn=_lever_skill,
    ),
    "stick": ObjectSpec(
        name="stick", subtask=subtask_of("stick"), slot=3,
        parts=(BodyPart("stick_link", "stick.xml", (-0.14, 0.56, 0.02), extra=_slides("stick") + _STICK_SITES,
                        quat=_Q_Z180),
               BodyPart("pegblock", "peg_block.xml", (-0.38, 0.62, 0.0), quat=_Q_Z90)),
        dependencies=("stick_dependencies.xml", "peg_block_dependencies.xml"),
        renames={"objGeom": "stick_geom", "hole": "pegblock_hole"},
        joint="stick_z", gripper=-1.0, release=True, gripper_fn=_stick_grip, gain=25.0, approach=(0.0, 0.0, 0.3),
        pos_fn=_stick_pos, quat_fn=body_quat("stick_link"), goal_fn=_stick_goal,
        success_fn=_stick_success, skill_fn=_stick_skill,
    ),
}

# Combination-dependent placement of the standard scene: (object, neighbour) -> shift of the
# object when the neighbour stands in the scene too.  The button box stands on top of the
# drawer; when the (taller) handle press replaces the drawer, the button box is raised so
# that the fingers clear the handle press while they push the button.
STACK_SHIFTS: dict[tuple[str, str], tuple[float, float, float]] = {
    ("button", "handle"): (0.0, 0.0, 0.17),
}

# object combinations of the standard scene that cannot work (checked at construction)
INCOMPATIBLE: dict[frozenset, str] = {
    frozenset({"handle", "lever"}): "the lever stands on top of the drawer; on the taller handle press its "
                                    "raised handle would leave the arm's reach (z <= 0.7)",
}


def compatible_choices(objects) -> list[tuple[str, ...]]:
    """All standard-scene object tuples (one per slot) that can stand together."""
    import itertools


    return [c for c in itertools.product(*SLOTS)
            if not any(combo <= set(c) for combo in INCOMPATIBLE)]


def check_compatible(objects) -> None:
    """Raise ValueError if the standard-scene objects ``objects`` cannot stand together."""
    objs = set(objects)
    for combo, why in INCOMPATIBLE.items():
        if combo <= objs:
            ok = [",".join(c) for c in compatible_choices(objects)]
            raise ValueError(f"objects {sorted(combo)} cannot stand together in the standard scene ({why}); "
                             f"compatible choices (slots 0-3): {ok}")


def placement_shifts(objects, layout: dict) -> dict[str, np.ndarray]:
    """Shift of each object's parts from their standard positions: the scene's ``shift``
    plus, in scenes that allow it (``layout.get("stack", True)``), :data:`STACK_SHIFTS`."""
    out = {}
    for o in objects:
        d = np.asarray(layout.get("shift", {}).get(o, (0.0, 0.0, 0.0)), dtype=float).copy()
        if layout.get("stack", True):
            for (obj, nb), dd in STACK_SHIFTS.items():
                if obj == o and nb in objects:
                    d += np.asarray(dd, dtype=float)
        out[o] = d
    return out


EXTRA_SCENES: dict[str, dict] = {}
