"""Stage ``embedding_maps`` (``fig:an1``, ``fig:tsne-feat-appendix``): the points of the
semantic-space maps for ``MAP_TASKS`` eval tasks -- the video demonstration (Demo.) and the
S-OnIS rollout that imitates it (OnIS; in the ablation variant ``no_h`` the same stage gives the
"OnIS wo/h" rollout) -- with the semantic skill embeddings of the dataset's sub-trajectories
(annotated episodes, by subtask).  The report projects the main run's and the variant's points
together with t-SNE and draws ``paper_figures/tsne_maps.png`` (:mod:`onis.report.maps`).

Semantic space: the CLIP window embedding Phi_V(v_{t:t+H}) (``onis.clip.embed``; H of the S-OnIS
encoder) -- the demonstration's from its stored frame embeddings, the rollout's from frames
rendered every ``data.frame_stride`` steps and embedded with the pipeline's backbone, the
dataset's from the annotated episodes' frame embeddings at ``SAMPLES_PER_SUBTASK`` seeded steps
per subtask.

Episodes: for each of the first ``MAP_TASKS`` eval tasks, the first Table 1 episode at the largest
K of ``evaluation.K`` (4) and the last level of ``evaluation.levels`` (``high``); the variant runs
the same seeds and dynamics.  Output JSON (``kind: embedding_maps``)::

    {"kind": "embedding_maps", "tasks": [{"task_id", "subtasks", "seed", "m", "b",
      "demo": [[D floats], ...], "rollout": {"points", "completed", "success"}}],
     "skills": {"points": [[D floats], ...], "subtask": [name, ...]}}
"""
from __future__ import annotations

import logging

import numpy as np

log = logging.getLogger(__name__)

MAP_TASKS = 6
SAMPLES_PER_SUBTASK = 40


def _windows(frame_emb, frame_index, T: int, H: int, stride: int) -> np.ndarray:
    from onis.clip.embed import clip_embeddings_all

    return clip_embeddings_all(frame_emb, np.asarray(frame_index), int(T), H)[::max(1, stride)]


def dataset_skills(index_path: str, emb_path: str, H: int, seed: int, per_subtask: int = SAMPLES_PER_SUBTASK):
    """(window embeddings (n, D), subtask name per row) of the annotated episodes."""
    from onis.clip.embed import clip_embedding
    from onis.data.index import DatasetIndex
    from onis.clip.embed import Embeddings

    rng = np.random.default_rng(seed)
    idx, emb = DatasetIndex(index_path), Embeddings(emb_path)
    pool: dict[str, list] = {}
    for ref in idx.episodes(kind="annotated"):
        sid = ref.load(["subtask_ids"])["subtask_ids"].astype(np.int64)
        fe, fi = emb.frames(ref.key)
        for t in range(0, len(sid) - H, max(1, H // 2)):
            pool.setdefault(ref.subtasks[int(sid[t])], []).append((fe, fi, t))
    X, names = [], []
    for name in sorted(pool):
        rows = pool[name]
        for j in rng.choice(len(rows), size=min(per_subtask, len(rows)), replace=False):
            fe, fi, t = rows[int(j)]
            X.append(clip_embedding(fe, fi, t, H))
            names.append(name)
    emb.close()
    idx.close()
    return np.stack(X), names


def rollout_windows(policy, spec, cfg, backbone, H: int, stride: int):
    """Run ``spec`` with ``policy``, filmed every ``stride`` steps: (windows, result)."""
    from onis.envs import MultiStageMetaWorld

    from .gallery import FilmedEnv
    from .harness import run_cell
    from .stage import env_kwargs

    env = FilmedEnv(MultiStageMetaWorld(subtasks=spec.subtasks, render_size=int(cfg.data.render_size),
                                        camera=cfg.env.camera, **env_kwargs(cfg)), stride)
    res = run_cell(policy, [spec], envs=[env])[0]
    frames = np.stack(env.frames)
    env.env.close()
    fe = backbone.encode_images(frames)
    return _windows(fe, np.asarray(env.steps), res.steps, H, stride), res


def run_stage(cfg, inputs, out: str, threads: int, rec=None) -> dict:
    from onis.utils.seeding import setup_torch
    from onis.utils.errors import need
    from onis.utils.io import atomic_write_json
    from onis.utils.seeding import derive_seed

    from .agent import OnISAgent, eval_demo_source
    from .demos import Demonstrations
    from .stage import specs_from_config

    seed = derive_seed(int(cfg.evaluation.seed), "embedding_maps") % (2**31)
    setup_torch(threads, seed)
    agent = OnISAgent.from_inputs(cfg, "s_onis", inputs)
    demos = Demonstrations(inputs.index, (inputs.emb or {}).get("eval_demos"))
    demo_of = eval_demo_source(demos, "video")
    policy = agent.policy(demo_of)
    H, stride = agent.H, int(cfg.data.frame_stride)
    sk, sk_names = dataset_skills(inputs.index, need((inputs.emb or {}).get("annotated"), "annotated embeddings"),
                                  H, seed)
    specs, seen = [], set()
    K, level = max(cfg.evaluation.K), list(cfg.evaluation.levels)[-1]
    for sp in specs_from_config(cfg):
        if sp.K == K and sp.level == level and sp.task_id not in seen and len(seen) < MAP_TASKS:
            seen.add(sp.task_id)
            specs.append(sp)
    r4 = lambda x: np.asarray(x, np.float32).round(4).tolist()  # noqa: E731
    tasks = []
    for sp in specs:
        v = demo_of(sp)
        demo = _windows(v.frame_emb, v.frame_index, v.steps, H, stride)
        pts, res = rollout_windows(policy, sp, cfg, agent.backbone, H, stride)
        tasks.append({"task_id": sp.task_id, "subtasks": list(sp.subtasks), "seed": sp.seed, "m": sp.m, "b": sp.b,
                      "demo": r4(demo), "rollout": {"points": r4(pts), "completed": int(res.completed),
                                                    "success": bool(res.success)}})
        log.info("embedding_maps: task %d: %d/%d subtasks", sp.task_id, res.completed, sp.K)
    demos.close()
    atomic_write_json(out, {"kind": "embedding_maps", "tasks": tasks,
                            "skills": {"points": r4(sk), "subtask": sk_names}})
    return {"tasks": len(tasks), "completed": sum(t["rollout"]["completed"] for t in tasks)}
