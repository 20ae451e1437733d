"""Compose the multi-stage Meta-world scene from the `metaworld` package's own MJCF assets.

No asset file is copied into this repository: at run time we read the package's
arm, table and object files, inline the object bodies (renaming the few names that
clash between objects), and compile one MuJoCo model.

Object placement is given per object as the world position of its root body; the
layout in :mod:`onis.envs.objects` is designed so that every order of the subtasks is
feasible (the door swings open to the left, away from the other objects).
"""
from __future__ import annotations

import copy
import functools
import os
import re
from dataclasses import dataclass

import mujoco
import numpy as np

__all__ = ["assets_dir", "BodyPart", "compose_xml", "build_model"]


@functools.lru_cache(maxsize=1)
def assets_dir() -> str:
    import metaworld

    return os.path.join(os.path.dirname(metaworld.__file__), "assets")


@dataclass(frozen=True)
class BodyPart:
    """One root body of an object: a file of the package (objects/assets/<file>) placed at pos."""

    name: str                 # name of the wrapping body
    file: str                 # body file under objects/assets/
    pos: tuple[float, float, float]
    extra: str = ""           # extra XML inside the wrapping body (sites, freejoint)
    quat: tuple[float, float, float, float] | None = None
    subs: tuple[tuple[str, str], ...] = ()   # literal text substitutions in the file (e.g. name a joint)


def _strip_include(text: str) -> str:
    text = re.sub(r"<\?xml[^>]*>", "", text)
    text = re.sub(r"<!--.*?-->", "", text, flags=re.S)
    text = re.sub(r"</?mujocoinclude[^>]*>", "", text)
    return text


def _rename(text: str, renames: dict[str, str]) -> str:
    for old, new in renames.items():
        text = re.sub(rf'(\b(?:name|joint|body|site|geom|body1|body2|joint1)=")({re.escape(old)})(")',
                      rf"\g<1>{new}\g<3>", text)
    return text


def _fmt(v) -> str:
    return " ".join(f"{float(x):.6g}" for x in v)


def compose_xml(parts: list[tuple[BodyPart, dict[str, str]]], dependencies: list[str],
                extra_world: str = "") -> str:
    """Return the XML of the whole scene.

    parts: (body part, renames) in order; dependencies: files under objects/assets/.
    """
    root = assets_dir()
    base = os.path.join(root, "sawyer_xyz")
    inc = []
    for dep in ["../scene/basic_scene.xml"] + [f"../objects/assets/{d}" for d in dependencies] + [
        "../objects/assets/xyz_base_dependencies.xml"
    ]:
        path = os.path.normpath(os.path.join(base, dep))
        if path not in inc:
            inc.append(path)
    bodies = []
    for part, renames in parts:
        with open(os.path.join(root, "objects", "assets", part.file)) as f:
            body = _rename(_strip_include(f.read()), renames)
        for old, new in part.subs:
            if old not in body:
                raise ValueError(f"substitution {old!r} not found in {part.file}")
            body = body.replace(old, new)
        quat = f' quat="{_fmt(part.quat)}"' if part.quat else ""
        bodies.append(f'<body name="{part.name}" pos="{_fmt(part.pos)}"{quat}>{part.extra}{body}</body>')
    includes = "\n".join(f'  <include file="{p}"/>' for p in inc)
    return f"""<mujoco model="onis_multistage">
  <compiler meshdir="{base}" texturedir="{base}"/>
{includes}
  <worldbody>
    <include file="{os.path.join(root, 'objects', 'assets', 'xyz_base.xml')}"/>
    <camera name="scene" mode="fixed" pos="0.75 0.1 1.05" xyaxes="0.637 0.771 0 -0.538 0.445 0.716" fovy="52"/>
    <camera name="top" mode="fixed" pos="0 0.68 1.55" xyaxes="1 0 0 0 1 0" fovy="50"/>
    <camera name="front" mode="fixed" pos="0 0.05 1.25" xyaxes="1 0 0 0 0.864 0.503" fovy="45"/>
    {''.join(bodies)}
    {extra_world}
  </worldbody>
  <actuator>
    <position ctrllimited="true" ctrlrange="-1 1" joint="r_close" kp="400" user="1"/>
    <position ctrllimited="true" ctrlrange="-1 1" joint="l_close" kp="400" user="1"/>
  </actuator>
  <equality>
    <weld body1="mocap" body2="hand" solref="0.02 1"/>
  </equality>
</mujoco>"""


def build_model(xml: str) -> mujoco.MjModel:
    """The compiled scene: a private copy of the model compiled once per XML (compiling reads the
    package's meshes, ~0.25 s a call; a copy ~0.02 s). Every environment of a scene shares its XML
    (objects move by offsets at reset), and a copy is free to change (``visual_shift``)."""
    return copy.deepcopy(_compiled(xml))


@functools.lru_cache(maxsize=8)
def _compiled(xml: str) -> mujoco.MjModel:
    model = mujoco.MjModel.from_xml_string(xml)
    # fast headless rendering: no shadows, no multisampling (with them 5-8 fps, without 40-100 fps)
    model.light_castshadow[:] = 0
    model.vis.quality.offsamples = 0
    # the mocap weld as Meta-world sets it (SawyerMocapBase.reset_mocap_welds)
    for i in range(model.neq):
        if model.eq_type[i] == mujoco.mjtEq.mjEQ_WELD:
            model.eq_data[i] = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 5.0])
    return model
