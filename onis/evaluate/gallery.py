"""Stage ``rollout_gallery``: GIFs of S-OnIS rollouts (video demonstrations) so that a reader
sees how it succeeds and how it fails -- for each K of ``GALLERY_KS``, the first episode of
the Table 1 run (``results/eval/onis_s_onis_video.json``) that succeeded and the first that
failed are replayed one at a time with the same agent, demonstration, seed and dynamics,
filmed every ``stride`` steps.

The replay runs alone where the table's episode ran in a batch, so the outcome can differ
(batched float arithmetic): a GIF is named by the table's outcome
(``rollout_s_onis_K<K>_<success|failure>.gif``, beside the manifest) and captioned with
both; the manifest (``paper_figures/gallery.json``, the stage's declared output) lists them::

    {"episodes": [{"gif", "K", "task_id", "subtasks", "level", "episode", "seed", "m", "b",
                   "table_success", "table_completed", "success", "completed", "steps"}, ...]}
"""
from __future__ import annotations

import json
import logging
import os

import numpy as np

log = logging.getLogger(__name__)

GALLERY_KS = (1, 4)


class FilmedEnv:
    """An environment that keeps a frame every ``stride`` steps (and the first and last), and
    the step of each frame (``steps``)."""

    def __init__(self, env, stride: int):
        self.env, self.stride, self.frames, self.steps = env, int(stride), [], []

    @property
    def subtasks(self):
        return self.env.subtasks

    @property
    def t(self):
        return self.env.t

    def reset(self, **kw):
        out = self.env.reset(**kw)
        self.frames, self.steps = [self.env.render()], [0]
        return out

    def step(self, action):
        out = self.env.step(action)
        if self.env.t % self.stride == 0 or out[2] or out[3]:
            self.frames.append(self.env.render())
            self.steps.append(int(self.env.t))
        return out


def pick_episodes(records: list[dict], Ks=GALLERY_KS) -> list[tuple[dict, bool]]:
    """For each K: the first successful and the first failed record (where there is one)."""
    out = []
    for K in Ks:
        for want in (True, False):
            r = next((r for r in records if int(r["K"]) == K and bool(r["success"]) == want), None)
            if r is not None:
                out.append((r, want))
    return out


def write_gif(path: str, frames, fps: int = 10) -> None:
    import imageio.v2 as imageio

    from onis.utils.io import atomic_path

    with atomic_path(path) as tmp:
        imageio.mimsave(tmp, [np.asarray(f) for f in frames], format="GIF", duration=1.0 / fps, loop=0)


def run_stage(cfg, results_path: str, inputs, manifest: str, threads: int, rec=None, stride: int = 3,
              render_size: int = 96) -> dict:
    from onis.envs import MultiStageMetaWorld
    from onis.utils.seeding import setup_torch
    from onis.utils.io import atomic_write_json
    from onis.utils.seeding import derive_seed

    from .agent import OnISAgent, eval_demo_source
    from .demos import Demonstrations
    from .harness import EpisodeSpec, run_cell
    from .stage import env_kwargs

    setup_torch(threads, derive_seed(int(cfg.evaluation.seed), "rollout_gallery"))
    with open(results_path) as f:
        records = json.load(f)["episodes"]
    agent = OnISAgent.from_inputs(cfg, "s_onis", inputs)
    demos = Demonstrations(inputs.index, (inputs.emb or {}).get("eval_demos"))
    policy = agent.policy(eval_demo_source(demos, "video"))
    fields = EpisodeSpec.__dataclass_fields__
    out_dir = os.path.dirname(manifest) or "."
    os.makedirs(out_dir, exist_ok=True)
    shown = []
    for r, table_success in pick_episodes(records):
        spec = EpisodeSpec(**{k: r[k] for k in fields})
        env = FilmedEnv(MultiStageMetaWorld(subtasks=spec.subtasks, render_size=render_size, camera=cfg.env.camera,
                                            **env_kwargs(cfg)), stride)
        res = run_cell(policy, [spec], envs=[env])[0]
        gif = os.path.join(out_dir, f"rollout_s_onis_K{spec.K}_{'success' if table_success else 'failure'}.gif")
        write_gif(gif, env.frames)
        env.env.close()
        shown.append({"gif": gif, "K": spec.K, "task_id": spec.task_id, "subtasks": list(spec.subtasks),
                      "level": spec.level, "episode": spec.episode, "seed": spec.seed, "m": spec.m, "b": spec.b,
                      "table_success": table_success, "table_completed": int(r["completed"]),
                      "success": bool(res.success), "completed": int(res.completed), "steps": int(res.steps)})
        log.info("rollout_gallery: K=%d task %d (%s): table %s, replay %s (%d/%d) -> %s", spec.K, spec.task_id,
                 spec.level, "success" if table_success else "failure", "success" if res.success else "failure",
                 res.completed, spec.K, gif)
    demos.close()
    atomic_write_json(manifest, {"episodes": shown})
    return {"gifs": len(shown), "replays_matching_table": sum(s["success"] == s["table_success"] for s in shown)}
