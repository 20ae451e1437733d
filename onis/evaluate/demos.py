"""The one-shot demonstrations of the evaluation episodes.

An evaluation episode (task, K, level, episode) is given ONE demonstration of its task's
first K subtasks, in one modality:

* ``video``: the recorded demonstration ``eval_demos.h5`` number ``episode % n_demos`` of
  the eval task (a full-task expert run in stationary dynamics, never used in training),
  cut at the step where its K-th subtask is done; the policy sees its frame embeddings
  (``emb_eval_demos.h5``), never its states or actions;
* ``language``: the episode-level instruction of the K subtasks
  (``onis.data.instructions.episode_instruction``), e.g. "slide the puck, then open the door".
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from onis.data.instructions import episode_instruction, variant_instruction


@dataclass
class VideoDemo:
    task_id: int
    K: int
    key: str
    steps: int                 # T_K: steps of the demo up to the end of subtask K
    frame_emb: np.ndarray      # (F, D) embeddings of the frames with index < steps
    frame_index: np.ndarray    # (F,) their step indices


def steps_until_done(subtask_ids: np.ndarray, K: int) -> int:
    """First step whose subtask in progress is beyond the K-th (the whole demo if none)."""
    after = np.flatnonzero(np.asarray(subtask_ids) >= K)
    return int(after[0]) if len(after) else int(len(subtask_ids))


class Demonstrations:
    """Video demonstrations by task (from the index and the frame-embedding file):
    ``kind="eval_demos"`` the eval tasks' one-shot demonstrations (``emb_eval_demos.h5``; the
    evaluation only), ``kind="val_demos"`` the VALIDATION demonstrations of the train tasks
    (``emb_val_demos.h5``; model selection, :mod:`onis.evaluate.selection`)."""

    def __init__(self, index_path: str, emb_path: str | None, kind: str = "eval_demos"):
        from onis.data.index import DatasetIndex

        self.index = DatasetIndex(index_path)
        self.kind = kind
        self.by_task: dict[int, list] = {}
        for ep in self.index.episodes(kind=kind):
            self.by_task.setdefault(ep.task_id, []).append(ep)
        self.emb_path = emb_path
        self._emb = None
        self._cache: dict = {}

    def _embeddings(self):
        if self._emb is None:
            if not self.emb_path:
                raise ValueError(f"video demonstrations need the frame embeddings (emb_{self.kind}.h5)")
            from onis.clip.embed import Embeddings

            self._emb = Embeddings(self.emb_path)
        return self._emb

    def video(self, task_id: int, K: int, episode: int) -> VideoDemo:
        demos = self.by_task.get(task_id)
        if not demos:
            raise KeyError(f"no demonstration ({self.kind}) of task {task_id} in the index")
        ref = demos[episode % len(demos)]
        key = (ref.key, K)
        if key not in self._cache:
            T = steps_until_done(ref.load(["subtask_ids"])["subtask_ids"], K)
            fe, fi = self._embeddings().frames(ref.key)
            keep = fi < T
            self._cache[key] = VideoDemo(task_id, K, ref.key, T, fe[keep], fi[keep])
        return self._cache[key]

    def close(self):
        if self._emb is not None:
            self._emb.close()
        self.index.close()


def instruction(subtasks, variant: str = "none") -> str:
    """The episode-level instruction of ``subtasks``; ``variant``: a held-out rephrasing
    (``onis.data.instructions.REPHRASINGS``, table:novellanguage) instead of the seen phrases."""
    return episode_instruction(list(subtasks)) if variant == "none" else variant_instruction(list(subtasks), variant)
