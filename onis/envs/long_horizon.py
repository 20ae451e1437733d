"""The long-horizon scene (paper Appendix, ``tbl: long_horizon``): 10 objects, K = 1..10.

Extra objects (one Meta-world task each; success re-implemented from the task's
``evaluate_state`` formula and threshold, skill = the task's scripted policy, as in
:mod:`onis.envs.objects`):

* ``dial``   -- "turn dial"        (dial-turn-v3),
* ``faucet`` -- "open faucet"      (faucet-open-v3),
* ``coffee`` -- "press coffee button" (coffee-button-v3, the machine without the mug),
* ``window`` -- "open window"      (window-open-v3, the horizontal window).

Layout (world frame, metres; roots, before the per-episode jitter of +-0.02).  The scene is its
own: no door (its quarter-circle sweep takes the whole front-left); slot objects keep their specs
and are moved by the scene's ``shift``; raised objects stand on fixed boxes (``_pedestal``):

* right:  drawer (0.36, 0.85) with the button box on top (standard places),
* centre: puck (0.10, 0.60) -> goal (0.10, 0.85) (standard); window raised (0.0, 0.96, z 0.62)
  on two posts behind and above the puck goal, handle slides +x at y 0.865,
* front centre: faucet (0.0, 0.55) turned by 180 deg (handle starts towards +y, opens to -x);
  dial (0.21, 0.47) between the puck and the drawer,
* left back: handle press (-0.12, 0.92); lever (-0.38, 0.86) raised 0.10 on a block,
* far left: peg block (-0.45, 0.56) with the stick (-0.26, 0.50) in front of it; the coffee
  machine raised 0.33 (-0.44, 0.70) on a pillar behind the peg block, button at y 0.48, z 0.63.

Where the objects got in each other's way (measured with ``experiments/long_horizon_expert.py``:
the scripted expert on all 24 orders of ``onis.constants.TASK_SETS["long_horizon"]``, 17 of 24
complete at m = 0 before): the faucet handle's tip touched the puck goal's net (faucet y 0.57 ->
0.55: alone it failed 6 of 20 seeds, then 0 of 36); the open faucet's handle lay over the stick
(stick 5 cm further left); a hand that had inserted the stick lifted into the coffee machine above
it (the scene's ``overhangs``: under the machine a low hand backs off to y 0.42 before it lifts);
a hand leaving the coffee button or the window travelled down and across into the machine or
the objects under the window (``descend_first``: off a raised object the hand backs away at its
height, comes down, then travels); the window's handle at y 0.895 was beyond the arm's reach at
its height for some jitters (window y 0.98 -> 0.96).  After: 21 / 23 / 21 of 24 orders complete
at m = 0 / -0.3 / +0.3 (the rest mostly the lever, which a hand arriving from an odd side loses).

Step budget: ``max_steps_per_subtask = 250`` (used when the caller passes none; the slowest
subtasks alone take up to ~180 steps: insert stick at m = +0.3, pull lever; a transit across the
scene takes up to ~70 more).
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from onis.constants import subtask_of

from .object_spec import ObjectSpec, body_quat, site_pos
from .scene import BodyPart

__all__ = ["LONG_HORIZON_OBJECTS", "LONG_HORIZON_SCENES"]


# --------------------------------------------------------------------------------------
# dial (Meta-world dial-turn-v3)
_DIAL_RADIUS = 0.05


def _dial_pos(env):
    # SawyerDialTurnEnvV3._get_pos_objects: dial centre + 0.05 (sin q, -cos q, 0)
    q = float(env.joint("dial_joint").qpos[0])
    return env.body("dial").xpos.copy() + _DIAL_RADIUS * np.array([np.sin(q), -np.cos(q), 0.0])


def _dial_goal(env):
    # reset_model: target = obj_init_pos + (0, 0.03, 0.03)
    return env.model_body("dial").pos.copy() + np.array([0.0, 0.03, 0.03])


def _dial_success(env):
    # SawyerDialTurnEnvV3: ||obj - target|| <= TARGET_RADIUS (0.07)
    return float(np.linalg.norm(_dial_pos(env) - _dial_goal(env))) <= 0.07


def _dial_skill(env, hand):
    # SawyerDialTurnV3Policy._desired_pos
    dial = _dial_pos(env) + np.array([0.05, 0.02, 0.09])
    if np.linalg.norm(hand[:2] - dial[:2]) > 0.02:
        return np.array([*dial[:2], dial[2] + 0.11])     # Meta-world: z = 0.2 with the dial on the table
    if abs(hand[2] - dial[2]) > 0.02:
        return dial
    return dial + np.array([-0.05, 0.005, 0.0])


# --------------------------------------------------------------------------------------
# faucet (Meta-world faucet-open-v3), turned by 180 degrees about z: its handle starts pointing
# away from the arm (+y) and opens towards -x.  The task's offsets (goal, policy way points) are
# written in the faucet's frame and turned with it (_FAUCET_R).
_HANDLE_LENGTH = 0.175
_FAUCET_YAW = np.pi
_FAUCET_R = np.array([[np.cos(_FAUCET_YAW), -np.sin(_FAUCET_YAW), 0.0],
                      [np.sin(_FAUCET_YAW), np.cos(_FAUCET_YAW), 0.0], [0.0, 0.0, 1.0]]).round(12)
_FAUCET_QUAT = (float(np.cos(_FAUCET_YAW / 2)), 0.0, 0.0, float(np.sin(_FAUCET_YAW / 2)))


def _fr(v):
    return _FAUCET_R @ np.asarray(v, dtype=float)


def _faucet_pos(env):
    # SawyerFaucetOpenEnvV3._get_pos_objects: site handleStartOpen - 0.01 z
    return site_pos(env, "faucet_handleStartOpen") + np.array([0.0, 0.0, -0.01])


def _faucet_goal(env):
    # reset_model: target = obj_init_pos + (handle_length, 0, 0.125) (faucet frame)
    return env.model_body("faucetBase").pos.copy() + _fr([_HANDLE_LENGTH, 0.0, 0.125])


def _faucet_success(env):
    # compute_reward: obj = obs[4:7] + (-0.04, 0, 0.03); success: ||obj - target|| <= 0.07
    obj = _faucet_pos(env) + _fr([-0.04, 0.0, 0.03])
    return float(np.linalg.norm(obj - _faucet_goal(env))) <= 0.07


def _faucet_skill(env, hand):
    # SawyerFaucetOpenV3Policy._desired_pos (offsets in the faucet frame)
    pos = _faucet_pos(env) + _fr([-0.04, 0.0, 0.03])
    if np.linalg.norm(hand[:2] - pos[:2]) > 0.04:
        return pos + np.array([0.0, 0.0, 0.1])
    if abs(hand[2] - pos[2]) > 0.04:
        return pos
    return pos + _fr([0.1, 0.05, 0.0])


# --------------------------------------------------------------------------------------
# coffee machine button (Meta-world coffee-button-v3)
_COFFEE_MAX_DIST = 0.03


def _coffee_pos(env):
    return site_pos(env, "coffee_buttonStart")


def _coffee_goal(env):
    # reset_model: target = obj_init_pos + (0, -0.22, 0.3) + (0, max_dist, 0)
    return env.model_body("coffee_machine").pos.copy() + np.array([0.0, -0.22 + _COFFEE_MAX_DIST, 0.3])


def _coffee_success(env):
    # SawyerCoffeeButtonEnvV3: |target_y - obj_y| <= 0.02
    return abs(_coffee_goal(env)[1] - _coffee_pos(env)[1]) <= 0.02


def _coffee_skill(env, hand):
    # SawyerCoffeeButtonV3Policy._desired_pos
    pos = _coffee_pos(env) + np.array([0.0, 0.0, -0.07])
    if np.linalg.norm(hand[[0, 2]] - pos[[0, 2]]) > 0.02:
        return np.array([pos[0], hand[1], pos[2]])
    return pos + np.array([0.0, 0.2, 0.0])


# --------------------------------------------------------------------------------------
# window (Meta-world window-open-v3, sawyer_window_horizontal.xml)
def _window_pos(env):
    return site_pos(env, "handleOpenStart")


def _window_goal(env):
    # reset_model: target = obj_init_pos + (0.2, 0, 0)
    return env.model_body("window").pos.copy() + np.array([0.2, 0.0, 0.0])


def _window_success(env):
    # SawyerWindowOpenEnvV3: |obj_x - target_x| <= TARGET_RADIUS (0.05)
    return abs(_window_pos(env)[0] - _window_goal(env)[0]) <= 0.05


def _window_skill(env, hand):
    # SawyerWindowOpenV3Policy._desired_pos
    pos = _window_pos(env) + np.array([-0.03, -0.03, -0.08])
    if np.linalg.norm(hand[:2] - pos[:2]) > 0.04:
        return pos + np.array([0.0, 0.0, 0.3])
    if abs(hand[2] - pos[2]) > 0.02:
        return pos
    return pos + np.array([0.1, 0.0, 0.0])


def _zero_quat(env):
    return np.zeros(4)


LONG_HORIZON_OBJECTS: dict[str, ObjectSpec] = {
    "dial": ObjectSpec(
        name="dial", subtask=subtask_of("dial"), slot=-1,
        parts=(BodyPart("dial", "dial.xml", (0.0, 0.47, 0.0)),),
        dependencies=("dial_dependencies.xml",),
        renames={"knob_Joint_1": "dial_joint"},
        joint="dial_joint", gripper=1.0, gain=10.0, approach=(0.05, -0.03, 0.2),
        pos_fn=_dial_pos, quat_fn=body_quat("dial"), goal_fn=_dial_goal,
        success_fn=_dial_success, skill_fn=_dial_skill,
    ),
    "faucet": ObjectSpec(
        name="faucet", subtask=subtask_of("faucet"), slot=-1,
        parts=(BodyPart("faucetBase", "faucet.xml", (0.0, 0.55, 0.0), quat=_FAUCET_QUAT),),
        dependencies=("faucet_dependencies.xml",),
        renames={"knob_Joint_1": "faucet_joint", "handleStartOpen": "faucet_handleStartOpen",
                 "handleStartClose": "faucet_handleStartClose"},
        joint="faucet_joint", gripper=1.0, gain=25.0, approach=tuple(_fr([-0.04, -0.175, 0.15])),
        pos_fn=_faucet_pos, quat_fn=body_quat("faucet_link2"), goal_fn=_faucet_goal,
        success_fn=_faucet_success, skill_fn=_faucet_skill,
    ),
    "coffee": ObjectSpec(
        name="coffee", subtask=subtask_of("coffee"), slot=-1,
        parts=(BodyPart("coffee_machine", "coffeemachine.xml", (-0.19, 0.83, 0.30)),),
        dependencies=("coffeemachine_dependencies.xml",),
        renames={"goal_slidey": "coffee_slidey", "buttonStart": "coffee_buttonStart"},
        joint="coffee_slidey", gripper=-1.0, gain=10.0, approach=(0.0, -0.32, 0.23),
        pos_fn=_coffee_pos, quat_fn=body_quat("cmbutton"), goal_fn=_coffee_goal,
        success_fn=_coffee_success, skill_fn=_coffee_skill,
    ),
    "window": ObjectSpec(
        name="window", subtask=subtask_of("window"), slot=-1,
        parts=(BodyPart("window", "window_horiz.xml", (0.03, 1.0, 0.5)),),
        dependencies=("window_dependencies.xml",),
        joint="window_slide", gripper=1.0, gain=25.0, approach=(-0.07, -0.125, -0.08),
        pos_fn=_window_pos, quat_fn=_zero_quat, goal_fn=_window_goal,
        success_fn=_window_success, skill_fn=_window_skill,
    ),
}

def _pedestal(half, centre, rgba="0.35 0.3 0.25 1"):
    """A fixed box (collides) inside an object's root body: the stand of a raised object."""
    return (f'<geom type="box" size="{half[0]:.4g} {half[1]:.4g} {half[2]:.4g}" '
            f'pos="{centre[0]:.4g} {centre[1]:.4g} {centre[2]:.4g}" rgba="{rgba}" contype="1" conaffinity="1"/>')


# raised objects and their stands (geoms in the object's root body, relative to the root)
_COFFEE_Z = 0.33      # the coffee machine stands on a pillar behind the peg block
_WINDOW_Z = 0.62      # the window stands on two posts behind the puck goal
_LEVER_Z = 0.10       # the lever stands on a block
LONG_HORIZON_OBJECTS["coffee"] = replace(
    LONG_HORIZON_OBJECTS["coffee"],
    parts=(BodyPart("coffee_machine", "coffeemachine.xml", (-0.44, 0.70, _COFFEE_Z),
                    extra=_pedestal((0.075, 0.05, _COFFEE_Z / 2), (-0.025, 0.05, -_COFFEE_Z / 2))),))
LONG_HORIZON_OBJECTS["window"] = replace(
    LONG_HORIZON_OBJECTS["window"],
    parts=(BodyPart("window", "window_horiz.xml", (0.0, 0.96, _WINDOW_Z),
                    extra=_pedestal((0.015, 0.03, (_WINDOW_Z - 0.2) / 2), (-0.216, 0.03, -(_WINDOW_Z + 0.2) / 2))
                    + _pedestal((0.015, 0.03, (_WINDOW_Z - 0.2) / 2), (0.216, 0.03, -(_WINDOW_Z + 0.2) / 2))),))
LONG_HORIZON_OBJECTS["dial"] = replace(
    LONG_HORIZON_OBJECTS["dial"],
    parts=(BodyPart("dial", "dial.xml", (0.21, 0.47, 0.0)),))

LONG_HORIZON_SCENES: dict[str, dict] = {
    "long_horizon": {
        "objects": ("puck", "drawer", "button", "handle", "lever", "stick", "dial", "faucet", "coffee", "window"),
        # shifts of the slot objects from their standard-scene places
        "shift": {"handle": (-0.48, 0.04, 0.0), "lever": (-0.64, 0.11, _LEVER_Z - 0.168),
                  "stick": (-0.12, -0.06, 0.0)},
        # stands added to slot objects' root bodies (relative to the root)
        "extra": {"lever": _pedestal((0.04, 0.08, _LEVER_Z / 2), (-0.0125, 0.0, -_LEVER_Z / 2))},
        "stack": False,
        "descend_first": True,   # off a raised object: back away at its height, come down, then travel
        # a low hand under the raised coffee machine (x -0.56..-0.32) backs off to y 0.42 before it lifts
        "overhangs": (((-0.56, -0.32), 0.42),),
        "max_steps_per_subtask": 250,
    },
}
