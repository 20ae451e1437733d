"""Rule-based experts: Meta-world's scripted skills chained with transition moves.

For each stage the expert is in one of four phases, each a function of what the
policy sees (the hand and the objects, i.e. the observation), the current stage (the
subtask) and the known w_t -- no latched phase, no counter, like Meta-world's scripted
policies, whose tests assert that they are stateless:

* ``release``: the previous subtask carried its object (box lid, stick) and the hand is still
  at it with the fingers closed: hold still and open the gripper,
* ``retreat``: the hand is low and deep in the scene (y > RETREAT_Y, or in front of the scene's
  ``overhangs``, raised objects above it), away from the current object's way point: back away in -y,
* ``approach``: go to the current object's way point (in front of it or above it, at a safe
  height: lift first, then travel, then descend; in a scene with ``descend_first`` (raised
  objects, the long-horizon one), a hand above the travel height first backs away to RETREAT_Y
  at its height and comes down),
* ``skill``: the hand is engaged with the current object -- inside the box spanned by the way
  point and the object, widened by ENGAGE -- run the object's Meta-world scripted policy (same
  way points and gains).

Actions are P-controller moves, ``clip(p * (target - hand), -1, 1)``.  The expert knows
the hidden offset w_t that the next step adds (``info["w"]``) and compensates it:
``clip(a - w_scale * w, -1, 1)``, so the executed action equals the intended one whenever
``|a| + w_scale |w| <= 1``.  The same (observation, stage, w) always give the same action
(``tests/test_env.py``), so a Markov policy that is told the subtask and infers w_t can imitate it.
"""
from __future__ import annotations

import numpy as np

from onis.utils.numeric import clip

__all__ = ["Expert", "run_expert"]

RETREAT_Y = 0.52
SAFE_Z = 0.25
ENGAGE = 0.05          # margin of the engagement box around (way point, object), m
OPEN = 0.9             # gripper opening (obs[3]) above which the fingers count as open
AT_OBJECT = 0.08       # the hand is still at the object it carried (release), m


def _move(hand, target, p):
    return clip(p * (np.asarray(target) - hand), -1.0, 1.0)


class Expert:
    """Scripted expert for a :class:`MultiStageMetaWorld`: a function of (obs, stage, w).

    Args:
        env: the environment (the expert reads object positions and the known w_t).
        compensate: undo the hidden offset w_t (oracle compensation).
    """

    def __init__(self, env, compensate: bool = True):
        self.env = env
        self.compensate = compensate
        # the scene's raised objects a low hand must back out from under before it lifts: ((x_lo, x_hi), y)
        self.overhangs = tuple(getattr(env, "overhangs", None) or ())
        # scenes with raised objects: a hand above the travel height comes down before it travels
        self.descend_first = bool(getattr(env, "descend_first", False))

    def retreat_y(self, hand) -> float:
        """Where a low hand backs off to before it lifts: RETREAT_Y, or in front of a raised object above it."""
        return min([RETREAT_Y] + [y for (lo, hi), y in self.overhangs if lo <= hand[0] <= hi])

    def reset(self):
        """Nothing to reset (the expert keeps no state); kept for the policy interface."""

    # -- geometry ------------------------------------------------------------------------
    def _waypoint(self, spec):
        return self.env.model_body(spec.root).pos + np.asarray(spec.approach)

    def _engaged(self, spec, hand) -> bool:
        wp, obj = self._waypoint(spec), np.asarray(spec.pos_fn(self.env), dtype=float)
        lo, hi = np.minimum(wp, obj) - ENGAGE, np.maximum(wp, obj) + ENGAGE
        return bool(np.all(hand >= lo) and np.all(hand <= hi))

    def phase(self, obs, stage: int) -> str:
        """The phase at (obs, stage): ``release`` | ``retreat`` | ``approach`` | ``skill``."""
        env = self.env
        hand = np.asarray(obs[:3], dtype=float)
        spec = env.task_specs[stage]
        prev = env.task_specs[stage - 1] if stage > 0 else None
        if prev is not None and prev.release and float(obs[3]) < OPEN and \
                np.linalg.norm(hand - np.asarray(prev.pos_fn(env), dtype=float)) < AT_OBJECT:
            return "release"
        if self._engaged(spec, hand):
            return "skill"
        wp = self._waypoint(spec)
        travel_z = max(SAFE_Z, wp[2])
        far = np.linalg.norm(hand[:2] - wp[:2]) > 0.04
        if far and hand[1] > self.retreat_y(hand) + 0.02 and hand[2] < travel_z - 0.03:
            return "retreat"
        return "approach"

    def act(self, obs, info) -> np.ndarray:
        env = self.env
        stage = int(info["stage"])
        hand = np.asarray(obs[:3], dtype=float)
        a = np.zeros(4)
        if stage < env.K:
            spec = env.task_specs[stage]
            prev = env.task_specs[stage - 1] if stage > 0 else None
            phase = self.phase(obs, stage)
            if phase == "release":
                a[3] = -1.0
            elif phase == "skill":
                a[:3] = _move(hand, spec.skill_fn(env, hand), spec.gain)
                a[3] = spec.gripper_fn(env, hand) if spec.gripper_fn is not None else spec.gripper
            else:
                target = self._transit_target(spec, hand, phase)
                a[:3] = _move(hand, target, 25.0)
                # a carried object was let go: keep the fingers open while backing away
                a[3] = -1.0 if phase == "retreat" and prev is not None and prev.release else spec.gripper
        if self.compensate:
            a[:3] = clip(a[:3] - env.w_scale * float(info["w"]), -1.0, 1.0)
        return a.astype(np.float32)

    def _transit_target(self, spec, hand, phase):
        if phase == "retreat":
            return np.array([hand[0], self.retreat_y(hand), hand[2]])
        wp = self._waypoint(spec)
        travel_z = max(SAFE_Z, wp[2])
        if np.linalg.norm(hand[:2] - wp[:2]) > 0.04:
            if hand[2] < travel_z - 0.03:      # lift first, then travel at a safe height
                return np.array([hand[0], hand[1], travel_z])
            if self.descend_first and hand[2] > travel_z + 0.05:   # off a raised object: back away, then down
                if hand[1] > RETREAT_Y + 0.02:
                    return np.array([hand[0], RETREAT_Y, hand[2]])
                return np.array([hand[0], hand[1], travel_z])
            return np.array([wp[0], wp[1], travel_z])
        return wp


def run_expert(env, seed: int, compensate: bool = True, options: dict | None = None):
    """One episode of the expert on ``env``: returns (last obs, list of infos from reset on)."""
    expert = Expert(env, compensate=compensate)
    obs, info = env.reset(seed=seed, options=options)
    infos = [info]
    while True:
        obs, _, term, trunc, info = env.step(expert.act(obs, info))
        infos.append(info)
        if term or trunc:
            return obs, infos
