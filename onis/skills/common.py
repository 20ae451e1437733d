"""Shared pieces of the semantic-skill stages: inputs, embeddings, windows, labels, metrics.

Conventions (used by every module of ``onis.skills`` and written in the report):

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

import json
import logging
from dataclasses import dataclass
from typing import Iterable, Sequence

import numpy as np

log = logging.getLogger(__name__)


# --------------------------------------------------------------------------- inputs
@dataclass
class Inputs:
    """The named inputs of a stage command (``onis.cli.INPUTS``), as one bundle."""

    index: str | None = None
    backbone: str | None = None
    emb: dict | None = None          # key: "cfg<c>" | "annotated" | "eval_demos" | "val_demos" -> path
    s_onis: str | None = None
    u_onis: str | None = None
    labels: dict | None = None       # encoder -> path (--labels-<enc>)
    decoders: dict | None = None     # encoder -> path (--decoder-<enc>)
    transfer: dict | None = None     # encoder -> path (--transfer-<enc>)
    baselines: dict | None = None    # baseline -> path (--checkpoint of --baseline)


def emb_files(paths: Iterable[str]) -> dict:
    """{emb_key: path} of frame-embedding files, keyed by what each file says it embeds (its
    ``kind`` and ``config_id`` attributes, written by ``onis embed-frames``)."""
    import h5py

    out: dict = {}
    for p in paths:
        with h5py.File(p, "r") as f:
            key = emb_key(str(f.attrs["kind"]), int(f.attrs["config_id"]))
        if key in out:
            raise ValueError(f"--emb: {p} and {out[key]} both embed {key}")
        out[key] = p
    return out


def stage_inputs(args) -> Inputs:
    """The named inputs of a parsed stage command (absent flags: None / empty)."""
    from onis.constants import ENCODERS

    g = lambda k: getattr(args, k, None)  # noqa: E731
    inp = Inputs(index=g("index"), backbone=g("backbone"), emb=emb_files(g("emb") or ()), s_onis=g("s_onis"),
                 u_onis=g("u_onis"), labels={}, decoders={}, transfer={}, baselines={})
    for e in ENCODERS:
        for kind, d in (("labels", inp.labels), ("decoder", inp.decoders), ("transfer", inp.transfer)):
            if g(f"{kind}_{e}"):
                d[e] = g(f"{kind}_{e}")
    if g("checkpoint"):
        inp.baselines[args.baseline] = args.checkpoint
    return inp


def emb_key(kind: str, config_id: int) -> str:
    return f"cfg{config_id}" if kind == "train" else kind


class Embeddings:
    """Frame embeddings of one dataset file (``results/clip/emb_*.h5``), lazily opened."""

    def __init__(self, path: str):
        import h5py

        self.path = path
        self._f = h5py.File(path, "r")

    def frames(self, key: str) -> tuple[np.ndarray, np.ndarray]:
        g = self._f["data"][key]
        return g["frame_emb"][()].astype(np.float32), g["frame_index"][()].astype(np.int64)

    @property
    def attrs(self) -> dict:
        return {k: (v.decode() if isinstance(v, bytes) else v) for k, v in self._f.attrs.items()}

    def close(self):
        try:
            self._f.close()
        except Exception:  # pragma: no cover
            pass


def clip_window_embeddings(frame_emb: np.ndarray, frame_index: np.ndarray, T: int, H: int) -> np.ndarray:
    """Phi_V(v_{t:t+H}) for every step (onis.clip.embed), float32 (T, D)."""
    from onis.clip.embed import clip_embeddings_all

    out = clip_embeddings_all(frame_emb, frame_index, T, H)
    out = out.detach().cpu().numpy() if hasattr(out, "detach") else np.asarray(out)
    return out.astype(np.float32)


def video_tokens(frame_emb: np.ndarray, n_tokens: int) -> np.ndarray:
    """Phi_V(v_{0:T'}) as ``n_tokens`` ordered tokens: the frames cut into n_tokens
    contiguous chunks, each the normalised mean of its frame embeddings (n_tokens, D).
    (One token would lose the order of the subtasks, which is all that tells the 24
    orders of the same four subtasks apart.)"""
    F = frame_emb.shape[0]
    chunks = np.array_split(np.arange(F), n_tokens) if F >= n_tokens else [np.arange(F)] * n_tokens
    toks = np.stack([frame_emb[c].mean(0) if len(c) else frame_emb.mean(0) for c in chunks])
    return (toks / np.maximum(np.linalg.norm(toks, axis=1, keepdims=True), 1e-8)).astype(np.float32)


# --------------------------------------------------------------------------- labels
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


# --------------------------------------------------------------------------- metrics
def positive_runs(pred: np.ndarray) -> list[tuple[int, int]]:
    """[(start, end_inclusive)] of the runs of True."""
    p = np.asarray(pred, bool).astype(np.int8)
    d = np.diff(np.concatenate([[0], p, [0]]))
    return list(zip(np.flatnonzero(d == 1).tolist(), (np.flatnonzero(d == -1) - 1).tolist()))


def predicted_boundaries(done_pred: np.ndarray) -> list[int]:
    """One predicted skill boundary per run of positive decoder outputs: its middle step
    (the done label is a window centred on the change)."""
    return [(a + b) // 2 for a, b in positive_runs(done_pred)]


def true_boundaries(gt: np.ndarray) -> list[int]:
    """Steps i with gt_i != gt_{i+1} (the same convention as the done label)."""
    gt = np.asarray(gt)
    return np.flatnonzero(gt[:-1] != gt[1:]).tolist()


def match_boundaries(pred: Sequence[int], gt: Sequence[int], tol: int) -> int:
    """Number of one-to-one matches |p - g| <= tol (greedy, nearest first)."""
    pairs = sorted((abs(p - g), i, j) for i, p in enumerate(pred) for j, g in enumerate(gt) if abs(p - g) <= tol)
    used_p, used_g, n = set(), set(), 0
    for _, i, j in pairs:
        if i not in used_p and j not in used_g:
            used_p.add(i)
            used_g.add(j)
            n += 1
    return n


# --------------------------------------------------------------------------- misc
def setup_torch(threads: int, seed: int) -> None:
    """Fixed seeds, deterministic kernels, the command's thread count."""
    import torch

    from onis.utils.seeding import deterministic_kernels, seed_everything

    torch.set_num_threads(max(1, int(threads)))
    deterministic_kernels()
    seed_everything(seed)


def skill_names(cfg) -> list[str]:
    return list(cfg.env.subtasks)


def load_backbone(spec):
    from onis.clip import load_backbone as _lb

    return _lb(spec)


def backbone_name(bb) -> str:
    """``bb.label()`` (e.g. ``openai (ViT-B-32, weights sha256 ...)``), else its name."""
    lab = getattr(bb, "label", None)
    if callable(lab):
        return str(lab())
    return str(getattr(bb, "name", type(bb).__name__))


def read_backbone_spec(path: str | None):
    if path is None:
        return {"name": "random"}
    return path


def json_dumps(o) -> str:
    return json.dumps(o, sort_keys=True)


def _tqdm(it=None, **kw):
    from tqdm.auto import tqdm

    kw.setdefault("mininterval", 2.0)
    kw.setdefault("disable", None)
    return tqdm(it, **kw)
