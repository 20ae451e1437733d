"""``onis imitate``: one demonstration in, one rollout of the trained agent out.

Given a language instruction ("slide the puck, then open the door") or a demonstration
video (an .mp4/.gif, or a ``.npy``/``.npz`` array of frames (N, H, W, 3) uint8), a dynamics
level and a seed, the trained OnIS agent (``--encoder``) acts in the non-stationary
multi-stage environment; the rollout is written as an .mp4 and a per-step trace (JSON
lines: step, skill, dynamics code, subtask progress, hidden w_t).

The environment's task is ``--task`` if given, else the subtasks of the instruction, or
for a video (S-OnIS) the skill sequence inferred from it.
"""
from __future__ import annotations

import json
import logging
import os
from dataclasses import dataclass

import numpy as np

log = logging.getLogger(__name__)

VIDEO_SUFFIXES = (".mp4", ".gif", ".avi", ".mov", ".webm", ".npy", ".npz")


from onis.utils.errors import BadInput  # noqa: E402  (re-exported: onis.evaluate.imitate.BadInput)


def read_video(path: str) -> np.ndarray:
    """Frames (N, H, W, 3) uint8 of a video file or frame array."""
    if not os.path.exists(path):
        raise BadInput(f"video {path!r} does not exist")
    ext = os.path.splitext(path)[1].lower()
    if ext not in VIDEO_SUFFIXES:
        raise BadInput(f"video {path!r}: unsupported type {ext!r} (allowed: {', '.join(VIDEO_SUFFIXES)})")
    try:
        if ext == ".npy":
            frames = np.load(path)
        elif ext == ".npz":
            z = np.load(path)
            frames = z["frames"] if "frames" in z else z[list(z.keys())[0]]
        else:
            import imageio.v3 as iio

            frames = iio.imread(path, index=None)
    except Exception as e:  # noqa: BLE001 - any reader failure is a bad input
        raise BadInput(f"video {path!r} could not be read: {e}") from e
    frames = np.asarray(frames)
    if frames.ndim != 4 or frames.shape[-1] not in (3, 4) or len(frames) == 0:
        raise BadInput(f"video {path!r}: expected frames (N, H, W, 3), got shape {frames.shape}")
    if len(frames) < 2:
        raise BadInput(f"video {path!r}: 1 frame; a demonstration needs at least 2 (the skills are read from "
                       "windows of frames over time)")
    if frames.dtype != np.uint8:
        frames = np.clip(frames * (255.0 if frames.max() <= 1.0 else 1.0), 0, 255).astype(np.uint8)
    return np.ascontiguousarray(frames[..., :3])


def write_mp4(path: str, frames, fps: int = 30) -> None:
    import imageio.v2 as imageio

    from onis.utils.io import atomic_path

    with atomic_path(path) as tmp:
        w = imageio.get_writer(tmp, format="FFMPEG", fps=fps, codec="libx264", macro_block_size=1,
                               ffmpeg_log_level="error")
        for f in frames:
            w.append_data(np.asarray(f))
        w.close()


@dataclass
class ImitateResult:
    subtasks: list
    completed: int
    success: bool
    steps: int
    video: str
    trace: str
    skills: list


def imitate(cfg, agent, *, instruction: str | None = None, video: str | None = None, task: str | None = None,
            level: str = "stationary", m: float | None = None, seed: int = 0, out: str = "rollout.mp4",
            trace_path: str | None = None, video_stride: int | None = None, render_size: int = 224,
            camera: str | None = None, noise: str = "none", rewrite=None) -> ImitateResult:
    from onis.data.instructions import parse_instruction
    from onis.envs import DynamicsParams, MultiStageMetaWorld, sample_eval_dynamics

    from .agent import DemoContext
    from .harness import EpisodeSpec

    if (instruction is None) == (video is None):
        raise BadInput("give exactly one demonstration: an instruction or a video")
    if instruction is not None and not instruction.strip():
        raise BadInput("empty instruction: say what to do, e.g. \"slide the puck, then open the door\"")
    if instruction is not None:
        # the parser only tells the ENVIRONMENT which subtasks to build (``task`` says it
        # separately, so any wording works then); the agent reads the instruction through its
        # learned language encoder
        subtasks = None if task is not None else parse_instruction(instruction, allow_variants=True)
        demo = DemoContext("language", instruction=rewrite(instruction) if rewrite else instruction)
    else:
        frames = read_video(video)
        if noise != "none":   # noisyvisual: the video's frames corrupted as params video_noise says
            from onis.clip.noise import corrupt_frames, video_noise_from_cfg

            try:
                frames = corrupt_frames(frames, video_noise_from_cfg(cfg, noise), os.path.basename(video))
            except ValueError as e:
                raise BadInput(str(e)) from e
        stride = int(video_stride or cfg.data.frame_stride)
        import torch

        with torch.no_grad():
            emb = agent.backbone.encode_images(frames)
        demo = DemoContext("video", frame_emb=np.asarray(emb, np.float32),
                           frame_index=np.arange(len(frames)) * stride, steps=len(frames) * stride, key=("file", video))
        subtasks = None
    if task is not None:
        subtasks = parse_instruction(task, allow_variants=True)
    if subtasks is None:
        if agent.encoder != "s_onis":
            raise BadInput("a video demonstration with U-OnIS needs --task (the environment's subtasks)")
        subtasks = [agent.describe_skill(k) for k in agent.skill_sequence(demo)]
    known = list(cfg.env.subtasks)
    for s in subtasks:
        if s not in known:
            raise BadInput(f"subtask {s!r} is not in this scene (env.subtasks: {known})")
    rng = np.random.default_rng(seed)
    dyn = sample_eval_dynamics(level, rng, m_range=tuple(cfg.dynamics.eval_m),
                               levels={k: list(v) for k, v in cfg.dynamics.levels.items()})
    if m is not None:
        dyn = DynamicsParams(m=float(m), b=dyn.b, l=float(m))
    from .stage import env_kwargs

    env = MultiStageMetaWorld(subtasks=tuple(subtasks), render_size=render_size, camera=camera or cfg.env.camera,
                              **env_kwargs(cfg))
    spec = EpisodeSpec(task_id=-1, K=len(subtasks), level=level, episode=0, seed=seed, m=dyn.m, b=dyn.b)
    policy = agent.policy(lambda sp: demo)
    obs, info = env.reset(seed=seed, options={"dynamics": dyn})
    policy.reset([env], [spec])
    frames_out = [env.render()]
    trace = []
    done = False
    while not done:
        a = policy.act(obs[None], [info], np.ones(1, bool))[0]
        obs, _, term, trunc, info = env.step(a)
        step = dict(policy.trace[0][-1])
        step.update({"t": int(env.t), "skill_name": agent.describe_skill(step["skill"]),
                     "n_completed": int(info["n_completed"]), "w": float(info.get("w", np.nan)),
                     "action": [round(float(x), 4) for x in a]})
        trace.append(step)
        frames_out.append(env.render())
        done = term or trunc
    write_mp4(out, frames_out)
    trace_path = trace_path or os.path.splitext(out)[0] + ".trace.jsonl"
    from onis.utils.io import atomic_write_text

    atomic_write_text(trace_path, "".join(json.dumps(r) + "\n" for r in trace))
    env.close()
    skills = getattr(policy, "seq", [[]])[0]
    return ImitateResult(list(subtasks), int(info["n_completed"]), bool(info["success"]), int(env.t), out,
                         trace_path, [agent.describe_skill(k) for k in skills])
