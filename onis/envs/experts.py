"""Rule-based experts: Meta-world's scripted skills chained with transition moves.

For each stage the expert runs three phases:

* ``retreat``: back away from the object just handled (to y <= RETREAT_Y, then up),
* ``approach``: go to the next object's way point (in front of it, at a safe height),
* ``skill``: the object's Meta-world scripted policy (same way points and gains).

Actions are P-controller moves, ``clip(p * (target - hand), -1, 1)``.  The expert knows
the hidden offset w_t that the next step adds (``info["w"]``) and compensates it:
``clip(a - w_scale * w, -1, 1)``, so the executed action equals the intended one whenever
``|a| + w_scale |w| <= 1``.
"""
from __future__ import annotations

import numpy as np

__all__ = ["Expert", "run_expert"]

RETREAT_Y = 0.52
RELEASE_STEPS = 8
SAFE_Z = 0.25


def _move(hand, target, p):
    return np.clip(p * (np.asarray(target) - hand), -1.0, 1.0)


class Expert:
    """Scripted expert for a :class:`MultiStageMetaWorld`.

    Args:
        env: the environment (the expert reads object positions and the known w_t).
        compensate: undo the hidden offset w_t (oracle compensation).
    """

    def __init__(self, env, compensate: bool = True):
        self.env = env
        self.compensate = compensate
        self._stage = -1
        self._phase = "skill"

    def reset(self):
        self._stage = -1

    def _begin_stage(self, stage):
        self._stage = stage
        self._phase = "retreat" if stage > 0 else "approach"
        # a carried object (box lid, stick) is let go first: hold still with the gripper open
        prev = self.env.task_specs[stage - 1] if 0 < stage <= self.env.K else None
        self._release = RELEASE_STEPS if prev is not None and prev.release else 0
        self._open_retreat = self._release > 0

    def act(self, obs, info) -> np.ndarray:
        env = self.env
        stage = int(info["stage"])
        if info.get("t", 1) == 0 or stage < self._stage:
            self._stage = -1
        if stage != self._stage:
            self._begin_stage(stage)
        hand = np.asarray(obs[:3], dtype=float)
        if stage >= env.K:
            a = np.zeros(4)
        else:
            spec = env.task_specs[stage]
            a = np.zeros(4)
            if self._release > 0:
                self._release -= 1
                a[3] = -1.0
            else:
                target, p = self._target(spec, hand)
                a[:3] = _move(hand, target, p)
                if self._phase == "retreat" and self._open_retreat:
                    a[3] = -1.0
                elif self._phase == "skill" and spec.gripper_fn is not None:
                    a[3] = spec.gripper_fn(env, hand)
                else:
                    a[3] = spec.gripper
        if self.compensate:
            a[:3] = np.clip(a[:3] - env.w_scale * float(info["w"]), -1.0, 1.0)
        return a.astype(np.float32)

    def _waypoint(self, spec):
        root = self.env.model.body(spec.root).pos
        return root + np.asarray(spec.approach)

    def _target(self, spec, hand):
        if self._phase == "retreat":
            if hand[1] > RETREAT_Y + 0.02:
                return np.array([hand[0], RETREAT_Y, hand[2]]), 25.0
            self._phase = "approach"
        if self._phase == "approach":
            wp = self._waypoint(spec)
            travel_z = max(SAFE_Z, wp[2])
            if np.linalg.norm(hand[:2] - wp[:2]) > 0.04:
                if hand[2] < travel_z - 0.03:      # lift first, then travel at a safe height
                    return np.array([hand[0], hand[1], travel_z]), 25.0
                return np.array([wp[0], wp[1], travel_z]), 25.0
            if np.linalg.norm(hand - wp) > 0.03:
                return wp, 25.0
            self._phase = "skill"
        return spec.skill_fn(self.env, hand), spec.gain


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
