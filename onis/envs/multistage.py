"""The multi-stage Meta-world environment (paper Sec. 4, Appendix A).

A Sawyer arm and one object per slot on one table; a task is an ordered sequence of K
subtasks on those objects.  Subtask j counts only when it is achieved while it is the
current stage (after subtasks 0..j-1), and once counted it stays counted (latched).

State (140 dims, float64)::

    [0:3]    hand position (Meta-world's "hand" body)
    [3]      gripper opening, finger distance / 0.1 clipped to [0, 1]
    [4:140]  8 object blocks of 17 dims, block index = 2 * slot + option, where
             slot 0 = (box, puck), 1 = (handle, drawer), 2 = (button, lever), 3 = (door, stick)
             block: pos (3), quat (4, w x y z), joint qpos (1), joint qvel (1),
                    goal (3), initial pos (3), present (1)
             Blocks of objects that are not in the scene are zero.

Scenes with more than 8 objects (the long-horizon scene) append further 17-dim blocks.

Action (4 dims in [-1, 1]): end-effector delta xyz (x 1/100 m per step, Meta-world's
action_scale) and gripper effort.  The hidden offset w_t (see :mod:`onis.envs.dynamics`)
is added to the xyz part before execution.
"""
from __future__ import annotations

import atexit
import functools
from dataclasses import replace
import weakref
from typing import Sequence

import gymnasium as gym
import mujoco
import numpy as np

from onis.constants import CAMERAS, DEFAULT_OBJECTS, DEFAULT_SUBTASKS, SUBTASK_OBJECTS
from onis.utils.numeric import clip

from .dynamics import DynamicsParams, WProcess
from .objects import OBJECTS, SCENES, SLOTS
from .objects_extra import check_compatible, placement_shifts
from .scene import build_model, compose_xml

__all__ = ["MultiStageMetaWorld", "SUBTASKS", "DEFAULT_OBJECTS", "STATE_DIM", "ACTION_DIM",
           "BLOCK_DIM", "CAMERAS", "state_layout"]

STATE_DIM = 140
ACTION_DIM = 4
BLOCK_DIM = 17
SUBTASKS = SUBTASK_OBJECTS   # subtask -> object (onis.constants; OBJECTS is checked against it)

HAND_LOW = np.array([-0.525, 0.348, 0.05])
HAND_HIGH = np.array([0.525, 1.025, 0.7])
HAND_INIT = np.array([0.0, 0.5, 0.25])
ACTION_SCALE = 1.0 / 100
FRAME_SKIP = 5
MAX_STEPS_PER_SUBTASK = 150   # default step budget per subtask (scenes may set their own)

_LIVE_ENVS: "weakref.WeakSet[MultiStageMetaWorld]" = weakref.WeakSet()
_ATEXIT_REGISTERED = False


def _preload_llvm_users():
    """Import triton (a dependency of CUDA builds of torch) before the first GL context.

    Software OpenGL (Mesa llvmpipe) and triton each load their own LLVM; triton loaded
    *after* llvmpipe crashes the process (seen here: a segfault when torch's optimizer
    imports triton after a frame was rendered).  Loaded in the other order both work.
    """
    import importlib.util
    import sys

    if "triton" not in sys.modules and importlib.util.find_spec("triton") is not None:
        try:
            import triton  # noqa: F401
        except Exception:   # pragma: no cover - a broken triton must not stop rendering
            pass


def _close_renderers():   # free GL contexts before the interpreter tears EGL down
    for env in list(_LIVE_ENVS):
        env.close()


EXTRA_BLOCK_OBJECTS: tuple[str, ...] = tuple(
    sorted(o for o in OBJECTS if not any(o in opts for opts in SLOTS)))


def _block_index(obj: str) -> int:
    """State block of an object: slot objects first (2 * slot + option), then the others."""
    for s, options in enumerate(SLOTS):
        if obj in options:
            return 2 * s + options.index(obj)
    return 2 * len(SLOTS) + EXTRA_BLOCK_OBJECTS.index(obj)


def state_layout(objects: Sequence[str] = DEFAULT_OBJECTS) -> dict[str, slice]:
    """Named slices of the state vector (documentation and tests)."""
    lay = {"hand_pos": slice(0, 3), "gripper": slice(3, 4)}
    fields = (("pos", 3), ("quat", 4), ("qpos", 1), ("qvel", 1), ("goal", 3), ("init_pos", 3),
              ("present", 1))
    for options in SLOTS:
        for obj in options:
            start = 4 + BLOCK_DIM * _block_index(obj)
            for name, n in fields:
                lay[f"{obj}.{name}"] = slice(start, start + n)
                start += n
    return lay


class MultiStageMetaWorld(gym.Env):
    """Multi-stage Meta-world task with hidden, possibly time-varying dynamics.

    Args:
        subtasks: the ordered subtasks of the task (names from ``SUBTASKS``), 1 <= K <= 4.
        dynamics: hidden dynamics parameters (default: stationary m = 0).
        objects: ``scene="standard"``: the object in each of the 4 slots (default puck,
            drawer, button, door); ``scene="long_horizon"``: ignored (its 10 objects).
        scene: ``"standard"`` (4 slots, K <= 4) or ``"long_horizon"`` (10 objects, K <= 10).
        render_size: side of the square RGB frames returned by ``render()``.
        camera: one of ``CAMERAS``.
        max_steps: episode limit; default ``max_steps_per_subtask * K``.
        max_steps_per_subtask: default: the scene's ``max_steps_per_subtask``, else ``MAX_STEPS_PER_SUBTASK`` (150).
        w_scale: units of w_t on the action (see :mod:`onis.envs.dynamics`).
        jitter: half-width (m) of the uniform per-episode jitter of object positions.
        visual_shift: a :class:`onis.envs.visual_shift.VisualShift` (or its fields) applied to
            the rendering from ``camera`` (camera pose, lights, colours); the physics are unchanged.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20}

    def __init__(self, subtasks: Sequence[str] = DEFAULT_SUBTASKS,
                 dynamics: DynamicsParams | None = None, objects: Sequence[str] | None = None,
                 scene: str = "standard",
                 render_size: int = 64, camera: str = "scene", max_steps: int | None = None,
                 max_steps_per_subtask: int | None = None, w_scale: float = 0.8, jitter: float = 0.02,
                 seed: int | None = None, render_mode: str = "rgb_array", visual_shift=None):
        super().__init__()
        if scene not in SCENES:
            raise ValueError(f"unknown scene {scene!r}; valid scenes: {sorted(SCENES)}")
        self.scene = scene
        layout = SCENES[scene]
        if scene != "standard" or objects is None:
            objects = layout["objects"]
        objects = tuple(objects)
        if max_steps_per_subtask is None:
            max_steps_per_subtask = layout.get("max_steps_per_subtask", MAX_STEPS_PER_SUBTASK)
        self._validate(subtasks, objects, scene, render_size, camera, max_steps, max_steps_per_subtask,
                       w_scale, jitter, dynamics)
        self.objects = objects
        self.specs = [OBJECTS[o] for o in objects]
        self.dynamics = dynamics if dynamics is not None else DynamicsParams(m=0.0)
        self.render_size = int(render_size)
        self.camera = camera
        self._max_steps, self.max_steps_per_subtask = max_steps, int(max_steps_per_subtask)
        self._use_subtasks(subtasks)
        self.w_scale = float(w_scale)
        self.jitter = float(jitter)
        self.render_mode = render_mode
        self.overhangs = layout.get("overhangs", ())   # raised objects the expert backs out from under (x range, y)
        self.descend_first = bool(layout.get("descend_first", False))   # the expert comes down before it travels

        parts, deps = [], []
        shift = placement_shifts(objects, layout)   # per object (dx, dy, dz), objects_extra.py
        for spec in self.specs:
            d = shift[spec.name]
            for i, p in enumerate(spec.parts):
                extra = p.extra + (layout.get("extra", {}).get(spec.name, "") if i == 0 else "")   # e.g. a stand
                parts.append((replace(p, pos=tuple(np.asarray(p.pos) + d), extra=extra), spec.renames))
            deps.extend(spec.dependencies)
        self.model = build_model(compose_xml(parts, deps))
        if visual_shift is not None:
            from .visual_shift import apply_visual_shift

            apply_visual_shift(self.model, camera, visual_shift)
        self.data = mujoco.MjData(self.model)
        # named views of the data and the model, looked up once: a view reads and writes the live
        # arrays, and the name lookup was a fifth of a step's Python time
        self.body, self.geom, self.site, self.joint = (functools.lru_cache(maxsize=None)(f) for f in (
            self.data.body, self.data.geom, self.data.site, self.data.joint))
        self.model_body = functools.lru_cache(maxsize=None)(self.model.body)
        self._base_pos = {p.name: np.array(p.pos, dtype=float) + shift[s.name]
                          for s in self.specs for p in s.parts}
        self.offsets = {name: np.zeros(3) for name in self._base_pos}
        self._mocap_id = self.model.body_mocapid[self.model.body("mocap").id]
        self._jnt = {s.name: self.model.joint(s.joint) for s in self.specs}
        # each object's state block: (its offset, spec, qpos address, qvel address)
        self._blocks = [(4 + BLOCK_DIM * _block_index(s.name), s, int(self._jnt[s.name].qposadr[0]),
                         int(self._jnt[s.name].dofadr[0])) for s in self.specs]
        self._arm_qpos = None
        self._renderer = None

        n_blocks = max(8, 1 + max(_block_index(o) for o in objects))
        self.state_dim = 4 + BLOCK_DIM * n_blocks
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (self.state_dim,), np.float64)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (ACTION_DIM,), np.float32)
        self._seed = seed
        self._episodes = 0
        self._needs_reset = True

    def _use_subtasks(self, subtasks) -> None:
        self.subtasks = tuple(subtasks)
        self.K = len(self.subtasks)
        self.task_specs = [OBJECTS[SUBTASKS[s]] for s in self.subtasks]
        self.max_steps = int(self._max_steps) if self._max_steps is not None else self.max_steps_per_subtask * self.K
        self._needs_reset = True

    def set_subtasks(self, subtasks: Sequence[str]) -> None:
        """Retarget the environment to another task of its scene (the same objects, so the same
        compiled model): the next :meth:`reset` starts an episode of ``subtasks`` exactly as a new
        environment built for them would.  What an evaluation reuses instead of building one
        environment (a MuJoCo model and data, ~25 MB) per task."""
        self._validate(subtasks, self.objects, self.scene, self.render_size, self.camera, self._max_steps,
                       self.max_steps_per_subtask, self.w_scale, self.jitter, None)
        self._use_subtasks(subtasks)

    # ------------------------------------------------------------------ validation
    @staticmethod
    def _validate(subtasks, objects, scene, render_size, camera, max_steps, max_per, w_scale, jitter,
                  dynamics):
        if scene == "standard":
            if len(objects) != len(SLOTS):
                raise ValueError(f"objects must name one object per slot ({len(SLOTS)}), got {list(objects)}")
            for s, (obj, options) in enumerate(zip(objects, SLOTS)):
                if obj not in options:
                    raise ValueError(f"object {obj!r} cannot stand in slot {s}; slot {s} holds one of "
                                     f"{list(options)}")
                if obj not in OBJECTS:
                    raise ValueError(f"object {obj!r} is not available; available objects: {sorted(OBJECTS)}")
            check_compatible(objects)
        if isinstance(subtasks, str):
            raise ValueError("subtasks must be a sequence of subtask names, not one string")
        available = [OBJECTS[o].subtask for o in objects]
        if not 1 <= len(subtasks) <= len(objects):
            raise ValueError(f"K = {len(subtasks)} subtasks out of range [1, {len(objects)}] for scene {scene!r}")
        slots_used = {}
        for st in subtasks:
            if st not in SUBTASKS:
                raise ValueError(f"unknown subtask {st!r}; valid subtasks: {sorted(SUBTASKS)}")
            slot = OBJECTS[SUBTASKS[st]].slot
            if scene == "standard" and slot in slots_used:
                raise ValueError(f"subtasks {slots_used[slot]!r} and {st!r} use the same slot {slot} "
                                 f"({'|'.join(SLOTS[slot])}); one subtask per slot")
            if st in slots_used.values():
                raise ValueError(f"subtask {st!r} appears twice; each subtask at most once per task")
            slots_used[slot if scene == "standard" else st] = st
            if st not in available:
                raise ValueError(f"subtask {st!r} needs object {SUBTASKS[st]!r}, which is not in the scene "
                                 f"(scene objects: {list(objects)}); scene subtasks: {available}")
        if camera not in CAMERAS:
            raise ValueError(f"unknown camera {camera!r}; valid cameras: {list(CAMERAS)}")
        if not (isinstance(render_size, (int, np.integer)) and 16 <= render_size <= 1024):
            raise ValueError(f"render_size = {render_size!r} out of range [16, 1024]")
        if max_steps is not None and not (isinstance(max_steps, (int, np.integer)) and max_steps >= 1):
            raise ValueError(f"max_steps = {max_steps!r} must be a positive integer")
        if not (isinstance(max_per, (int, np.integer)) and max_per >= 1):
            raise ValueError(f"max_steps_per_subtask = {max_per!r} must be a positive integer")
        if not (0.0 <= float(w_scale) <= 1.0):
            raise ValueError(f"w_scale = {w_scale!r} out of range [0, 1]")
        if not (0.0 <= float(jitter) <= 0.05):
            raise ValueError(f"jitter = {jitter!r} out of range [0, 0.05]")
        if dynamics is not None and not isinstance(dynamics, DynamicsParams):
            raise ValueError(f"dynamics must be a DynamicsParams, got {type(dynamics).__name__}")

    # ------------------------------------------------------------------ gym API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if seed is None and self._episodes == 0:
            seed = self._seed            # the constructor's seed seeds the first episode
        super().reset(seed=seed)
        self._episodes += 1
        ep_seed = int(self.np_random.integers(2**63 - 1)) if seed is None else int(seed)
        rng_layout = np.random.default_rng([ep_seed, 0])
        rng_w = np.random.default_rng([ep_seed, 1])
        if options and "dynamics" in options:
            if not isinstance(options["dynamics"], DynamicsParams):
                raise ValueError("options['dynamics'] must be a DynamicsParams")
            self.dynamics = options["dynamics"]

        mujoco.mj_resetData(self.model, self.data)
        for spec in self.specs:
            off = np.zeros(3)
            off[:2] = rng_layout.uniform(-self.jitter, self.jitter, size=2)
            for p in spec.parts:
                self.offsets[p.name] = off
                self.model_body(p.name).pos = self._base_pos[p.name] + off
            self.data.qpos[self._jnt[spec.name].qposadr[0]] = spec.init_joint
        self._reset_hand()
        mujoco.mj_forward(self.model, self.data)
        self._init_pos = {s.name: s.pos_fn(self) for s in self.specs}
        self._goal = {s.name: s.goal_fn(self) for s in self.specs}
        self._obs_static = np.zeros(self.state_dim)   # the episode's constant entries of the state
        for b, spec, _, _ in self._blocks:
            self._obs_static[b + 9:b + 12] = self._goal[spec.name]
            self._obs_static[b + 12:b + 15] = self._init_pos[spec.name]
            self._obs_static[b + 15] = 1.0

        self._w = WProcess(self.dynamics, rng_w)
        self.t = 0
        self.n_completed = 0
        self.subtask_success = np.zeros(self.K, dtype=bool)
        self._prev_sat = np.array([t.success_fn(self) for t in self.task_specs])
        self._w_applied = 0.0
        self._needs_reset = False
        return self._obs(), self._info()

    def _reset_hand(self):
        arm = slice(0, 9)   # 7 arm joints + 2 fingers
        if self._arm_qpos is None:
            for _ in range(50):   # Meta-world's _reset_hand: hold the mocap at the start pose
                self.data.mocap_pos[self._mocap_id] = HAND_INIT
                self.data.mocap_quat[self._mocap_id] = np.array([1.0, 0.0, 1.0, 0.0])
                self.data.ctrl[:] = [-1.0, 1.0]
                mujoco.mj_step(self.model, self.data, nstep=FRAME_SKIP)
            self._arm_qpos = self.data.qpos[arm].copy()
            self._mocap0 = self.data.mocap_pos[self._mocap_id].copy()
            obj_q = {s.name: (self._jnt[s.name].qposadr[0], s.init_joint) for s in self.specs}
            mujoco.mj_resetData(self.model, self.data)
            for adr, q in obj_q.values():
                self.data.qpos[adr] = q
        self.data.qpos[arm] = self._arm_qpos
        self.data.qvel[:] = 0.0
        self.data.mocap_pos[self._mocap_id] = self._mocap0
        self.data.mocap_quat[self._mocap_id] = np.array([1.0, 0.0, 1.0, 0.0])
        self.data.ctrl[:] = [-1.0, 1.0]

    def step(self, action):
        if self._needs_reset:
            raise RuntimeError("call reset() before step()")
        a = clip(np.asarray(action, dtype=np.float64).reshape(ACTION_DIM), -1.0, 1.0)
        w = self._w.advance()
        self._w_applied = w
        delta = clip(a[:3] + self.w_scale * w, -1.0, 1.0) * ACTION_SCALE
        pos = clip(self.data.mocap_pos[self._mocap_id] + delta, HAND_LOW, HAND_HIGH)
        self.data.mocap_pos[self._mocap_id] = pos
        self.data.mocap_quat[self._mocap_id] = np.array([1.0, 0.0, 1.0, 0.0])
        self.data.ctrl[:] = [a[3], -a[3]]
        mujoco.mj_step(self.model, self.data, nstep=FRAME_SKIP)
        # as Meta-world's SawyerXYZEnv.step: forward kinematics of the new state before the
        # observation and the success checks (mj_step leaves xpos one substep old)
        mujoco.mj_forward(self.model, self.data)
        self.t += 1

        reward = self._update_progress()
        terminated = self.n_completed == self.K
        truncated = (not terminated) and self.t >= self.max_steps
        if terminated or truncated:
            self._needs_reset = True
        return self._obs(), float(reward), bool(terminated), bool(truncated), self._info()

    def _update_progress(self) -> int:
        sat = np.array([t.success_fn(self) for t in self.task_specs])
        newly = 0
        # a subtask counts when it becomes satisfied while it is the current stage;
        # one satisfied out of order must be released and achieved again at its turn
        while self.n_completed < self.K:
            j = self.n_completed
            if sat[j] and not self._prev_sat[j]:
                self.subtask_success[j] = True
                self.n_completed += 1
                newly += 1
                # the next stage starts now: its condition must rise from here on
                continue
            break
        self._prev_sat = sat
        return newly

    # ------------------------------------------------------------------ observation
    def hand_pos(self) -> np.ndarray:
        return self.body("hand").xpos.copy()

    def _obs(self) -> np.ndarray:
        obs = self._obs_static.copy()
        obs[0:3] = self.body("hand").xpos
        fr, fl = self.body("rightclaw").xpos, self.body("leftclaw").xpos
        obs[3] = min(max(np.linalg.norm(fr - fl) / 0.1, 0.0), 1.0)
        qpos, qvel = self.data.qpos, self.data.qvel
        for b, spec, qa, da in self._blocks:
            obs[b:b + 3] = spec.pos_fn(self)
            obs[b + 3:b + 7] = spec.quat_fn(self)
            obs[b + 7] = qpos[qa]
            obs[b + 8] = qvel[da]
        return obs

    def _info(self) -> dict:
        return {
            "n_completed": int(self.n_completed),
            "stage": int(self.n_completed),
            "subtask_success": self.subtask_success.copy(),
            "success": bool(self.n_completed == self.K),
            "w": float(self._w.current),
            "w_applied": float(self._w_applied),
            "t": int(self.t),
        }

    # ------------------------------------------------------------------ rendering
    def render(self) -> np.ndarray:
        if self._renderer is None:
            _preload_llvm_users()
            self._renderer = mujoco.Renderer(self.model, self.render_size, self.render_size)
            _LIVE_ENVS.add(self)
            global _ATEXIT_REGISTERED
            if not _ATEXIT_REGISTERED:   # after mujoco's own GL atexit hook, so ours runs first
                atexit.register(_close_renderers)
                _ATEXIT_REGISTERED = True
        self._renderer.update_scene(self.data, camera=self.camera)
        return self._renderer.render()

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
