#!/usr/bin/env python
"""Render the pictures of the multi-stage scene in docs/: scene.png (scene and top cameras) and
long_horizon.png (the long-horizon scene: scene, top and front cameras, no jitter).

    python tools/render_scene.py [--out-dir docs] [--size 320]
"""
from __future__ import annotations

import argparse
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
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out-dir", default="docs")
    ap.add_argument("--size", type=int, default=320, help="frame size per camera (px)")
    a = ap.parse_args()
    main(a.out_dir, a.size)
