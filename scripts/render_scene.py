#!/usr/bin/env python
"""Render the README pictures of the multi-stage scene: docs/scene.png (scene and top cameras)
and docs/long_horizon.png when the long-horizon scene is available."""
from __future__ import annotations

import os
import sys

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from onis.envs import MultiStageMetaWorld  # noqa: E402


def main(out_dir="docs", size=320):
    import imageio.v2 as imageio

    os.makedirs(out_dir, exist_ok=True)
    env = MultiStageMetaWorld(render_size=size)
    env.reset(seed=0)
    frames = []
    for cam in ("scene", "top"):
        env.camera = cam
        frames.append(env.render())
    env.close()
    imageio.imwrite(os.path.join(out_dir, "scene.png"), np.concatenate(frames, axis=1))

    from onis.envs.objects import OBJECTS, SCENES

    if "long_horizon" in SCENES:   # the 10-object scene: scene, top and front cameras, no jitter
        objs = SCENES["long_horizon"]["objects"]
        env = MultiStageMetaWorld(scene="long_horizon", subtasks=[OBJECTS[o].subtask for o in objs],
                                  render_size=size, jitter=0.0)
        env.reset(seed=0)
        frames = []
        for cam in ("scene", "top", "front"):
            env.camera = cam
            frames.append(env.render())
        env.close()
        imageio.imwrite(os.path.join(out_dir, "long_horizon.png"), np.concatenate(frames, axis=1))


if __name__ == "__main__":
    main(*sys.argv[1:])
