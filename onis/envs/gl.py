"""Headless OpenGL backend for MuJoCo rendering: EGL by default, OSMesa as a fallback.

MuJoCo reads ``MUJOCO_GL`` when it is first imported, so this runs before ``import mujoco``.
When ``MUJOCO_GL`` is unset we probe EGL in a subprocess (a failing EGL can abort the
process) and fall back to OSMesa (``apt-get install libosmesa6``).  The choice is exported
in ``MUJOCO_GL`` (child processes inherit it) and reported by ``onis env-info``.
"""
from __future__ import annotations

import os
import subprocess
import sys
import warnings

_PROBE = "import mujoco; c = mujoco.GLContext(8, 8); c.make_current(); c.free()"


def _works(backend: str) -> bool:
    env = dict(os.environ, MUJOCO_GL=backend, PYOPENGL_PLATFORM=backend)
    try:
        r = subprocess.run([sys.executable, "-c", _PROBE], env=env, capture_output=True, timeout=60)
    except (OSError, subprocess.TimeoutExpired):
        return False
    return r.returncode == 0


def select_gl_backend() -> str:
    """Return the backend in use, choosing (and exporting) one if MUJOCO_GL is unset."""
    if os.environ.get("MUJOCO_GL"):
        return os.environ["MUJOCO_GL"]
    if "mujoco" in sys.modules:
        warnings.warn("mujoco was imported before onis.envs with MUJOCO_GL unset: headless rendering "
                      "may fail; set MUJOCO_GL=egl (or osmesa) or import onis.envs first", stacklevel=3)
        return "glfw"
    for backend in ("egl", "osmesa"):
        if _works(backend):
            os.environ["MUJOCO_GL"] = backend
            os.environ.setdefault("PYOPENGL_PLATFORM", backend)
            return backend
    os.environ["MUJOCO_GL"] = "egl"
    return "none"
