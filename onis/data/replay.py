"""Re-rendering a recorded episode: reset the environment with the episode's seed and
dynamics, step the recorded (executed) actions, render at the recorded frame steps -- here in
a shifted visual domain (:mod:`onis.envs.visual_shift`), for the real-world stand-in of
``tbl: realworld_noisy_finetune``.

MuJoCo is deterministic and a visual shift touches no physics, so the replay must visit the
recorded states; every step is checked against ``states`` and a divergence raises
:class:`ReplayError` (a dataset made by other code or other ``env`` params cannot be replayed).
"""
from __future__ import annotations

import json
from typing import Any

import numpy as np

__all__ = ["ReplayError", "replay_frames"]

STATE_ATOL = 1e-4   # float32 states; the replay is bit-identical in practice (tests)


class ReplayError(RuntimeError):
    pass


def replay_frames(cfg: Any, ep: Any, visual_shift=None, api: Any = None) -> np.ndarray:
    """The frames (F, S, S, 3) uint8 of HDF5 episode group ``ep`` re-rendered at its
    ``frame_index`` steps with ``visual_shift`` (None: the recording's own domain), at the
    file's render size, with ``cfg.env``'s settings."""
    from .generate import _env_api, make_env

    api = _env_api(api)
    a = ep.attrs
    subtasks = json.loads(a["subtasks"]) if isinstance(a["subtasks"], (str, bytes)) else list(a["subtasks"])
    states = ep["states"][()]
    actions = ep["executed_actions"][()] if "executed_actions" in ep else ep["actions"][()]
    frame_index = ep["frame_index"][()]
    dyn = api.DynamicsParams(m=float(a["m"]), b=float(a["b"]), l=float(a["l"]))
    env = make_env(api, cfg, subtasks, dyn, int(a["seed"]), visual_shift=visual_shift)
    want = set(int(t) for t in frame_index)
    frames = []
    try:
        obs, _ = env.reset(seed=int(a["seed"]))
        for t in range(len(states)):
            if not np.allclose(np.asarray(obs, np.float32), states[t], atol=STATE_ATOL):
                err = float(np.abs(np.asarray(obs, np.float32) - states[t]).max())
                raise ReplayError(f"episode {ep.name}: the replay left the recorded states at step {t} "
                                  f"(max |diff| {err:.2e}); were the data made with other env params or code?")
            if t in want:
                frames.append(np.ascontiguousarray(env.render()))
            obs, *_ = env.step(actions[t])
    finally:
        env.close()
    if len(frames) != len(frame_index):
        raise ReplayError(f"episode {ep.name}: rendered {len(frames)} frames, the recording has {len(frame_index)}")
    return np.stack(frames) if frames else np.zeros((0, 0, 0, 3), np.uint8)
