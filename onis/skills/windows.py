"""The step conventions of the semantic skills: the skill set, windows, ground truth, done
labels, skill starts (used by every module of ``onis.skills`` and written in the report):

* **Skill set of S-OnIS** = the instruction set ``L`` of the scene: the subtask-level
  instructions of ``env.subtasks`` (in that order); skill ``k`` is ``L[k]``.
* **Windows.** S-OnIS looks ahead: ``z_t = Phi_enc(v_{t:t+H})`` (the frames of steps
  ``t .. t+H-1``, truncated at the episode end).  U-OnIS looks back:
  ``theta(., s_{t-H:t})`` sees the H states ``s_{t-H+1} .. s_t`` (padded with ``s_0`` at
  the episode start).
* **Ground truth of a step** (:func:`ground_truth`): for S-OnIS the subtask in progress
  at the *middle step* of its window, ``subtask_ids[t + (min(t+H, T) - t - 1) // 2]`` (for a
  window with at most one subtask change, the subtask that fills most of it); for U-OnIS
  the subtask in progress at step ``t`` (the last state of its window).  Subtasks are
  global indices into ``env.subtasks``.
* **Skill-done label** (Appendix B): ``done_t = 1`` iff the inferred skill changes between
  ``i`` and ``i+1`` for some ``i`` in ``[t-w, t+w]`` (:func:`done_labels`, w = 5).
* **Skill start** ``t0`` of step t: the first step of the current run of the same skill
  (:func:`segment_starts`), the decoder's ``s_{t0}``.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np


def skill_names(cfg) -> list[str]:
    """The skill set of S-OnIS: the scene's subtasks ``env.subtasks``, in that order."""
    return list(cfg.env.subtasks)


def done_labels(z: np.ndarray, window: int) -> np.ndarray:
    """Appendix B's skill-done label: 1 at t iff z_i != z_{i+1} for some i in [t-w, t+w]."""
    z = np.asarray(z)
    T = len(z)
    out = np.zeros(T, np.uint8)
    if T < 2:
        return out
    for i in np.flatnonzero(z[:-1] != z[1:]):
        out[max(0, i - window):min(T, i + window + 1)] = 1
    return out


def segment_starts(z: np.ndarray) -> np.ndarray:
    """t0 of each step: the first step of the run of equal skills that contains it."""
    z = np.asarray(z)
    T = len(z)
    if T == 0:
        return np.zeros(0, np.int64)
    new = np.ones(T, bool)
    new[1:] = z[1:] != z[:-1]
    starts = np.flatnonzero(new)
    return starts[np.searchsorted(starts, np.arange(T), side="right") - 1].astype(np.int64)


def collapse(seq: Sequence[int]) -> list[int]:
    """Repeats collapsed: [0, 0, 1, 1, 0] -> [0, 1, 0]."""
    out: list[int] = []
    for s in seq:
        s = int(s)
        if not out or out[-1] != s:
            out.append(s)
    return out


def window_middle(T: int, H: int) -> np.ndarray:
    """The middle step of every window v_{t:t+H} (windows shrink at the end), (T,) int64."""
    t = np.arange(T)
    return t + (np.minimum(t + H, T) - t - 1) // 2


def described_step(T: int, H: int, label_at: str) -> np.ndarray:
    """The step whose subtask the window v_{t:t+H} is taken to show (``skills.s_onis.label_at``):
    ``start`` -> t (the paper's pairing of v_{t:t+H} with l_t); ``middle`` -> its middle step."""
    if label_at == "start":
        return np.arange(T)
    if label_at == "middle":
        return window_middle(T, H)
    raise ValueError(f"label_at must be 'start' or 'middle', got {label_at!r}")


def window_of_step(T: int, H: int, label_at: str) -> np.ndarray:
    """The inverse of :func:`described_step`: for every step j the window that describes it
    (the last window t with described_step(t) <= j; the first window for the steps before
    the first described one), (T,) int64.  ``middle`` labels step j with Phi_enc of the
    window centred on it, so a label switches where the video switches, not H/2 steps early."""
    d = described_step(T, H, label_at)
    return np.maximum(np.searchsorted(d, np.arange(T), side="right") - 1, 0).astype(np.int64)


def ground_truth(subtask_ids: np.ndarray, subtasks: Sequence[str], skill_names: Sequence[str],
                 encoder: str, H: int) -> np.ndarray:
    """Global ground-truth subtask per step (see module docstring): S-OnIS: the subtask at
    the middle step of v_{t:t+H}; U-OnIS: the subtask at step t."""
    gidx = np.array([list(skill_names).index(s) for s in subtasks], np.int64)
    local = np.asarray(subtask_ids, np.int64)
    if encoder == "s_onis":
        local = local[window_middle(len(local), H)]
    elif encoder != "u_onis":
        raise ValueError(encoder)
    return gidx[local]


def state_windows(states: np.ndarray, H: int) -> np.ndarray:
    """(T, H, S): row t holds s_{t-H+1} .. s_t, padded with s_0 before the start."""
    T = states.shape[0]
    pad = np.concatenate([np.repeat(states[:1], H - 1, 0), states], 0)
    idx = np.arange(T)[:, None] + np.arange(H)[None]
    return pad[idx]
