"""Decoding a skill sequence from per-step skill scores (S-OnIS video path of Phi_enc).

``Phi_enc(v_{t:t+H})`` scores every skill at every step of a demonstration; its per-step
argmax flickers where a window straddles two subtasks or shows the arm travelling, and
the collapsed argmax is then no usable skill *sequence* for Algorithm 2.  The multi-stage
tasks have a structure that a decoder may use: a subtask, once done, stays done, so a
demonstration is a left-to-right sequence of distinct skills.  :func:`segment` finds

    argmax_{z_1..z_T}  sum_t score[t, z_t]  -  penalty * #{t : z_t != z_{t-1}}

over the sequences in which each skill forms at most one contiguous run (``unique=True``;
exact dynamic programming over (set of used skills, current skill), 2^S x S states, fine
for the S <= 10 skills of the scenes) or over all sequences (``unique=False``, the sticky
Viterbi).  ``penalty = 0`` with ``unique=False`` is the per-step argmax.
"""
from __future__ import annotations

import numpy as np

__all__ = ["segment", "decode", "ordered", "reward_segments", "name_segments"]


def _sticky(score: np.ndarray, penalty: float) -> np.ndarray:
    T, S = score.shape
    V = score[0].copy()
    back = np.zeros((T, S), np.int64)
    for t in range(1, T):
        j = int(V.argmax())
        switch = V[j] - penalty
        stay = V >= switch
        back[t] = np.where(stay, np.arange(S), j)
        V = np.where(stay, V, switch) + score[t]
    out = np.zeros(T, np.int64)
    s = int(V.argmax())
    for t in range(T - 1, -1, -1):
        out[t] = s
        s = back[t, s]
    return out


def _unique(score: np.ndarray, penalty: float) -> np.ndarray:
    T, S = score.shape
    if S > 12:
        raise ValueError(f"segment(unique=True) supports at most 12 skills, got {S}")
    nm = 1 << S
    NEG = -np.inf
    masks = np.arange(nm)
    has = (masks[:, None] >> np.arange(S)[None]) & 1 == 1          # (nm, S): skill s in mask
    V = np.full((nm, S), NEG)
    V[1 << np.arange(S), np.arange(S)] = score[0]
    # back pointers: previous (mask, skill); staying keeps both
    bm = np.zeros((T, nm, S), np.int32)
    bs = np.zeros((T, nm, S), np.int8 if S < 128 else np.int16)
    src = masks[:, None] ^ (1 << np.arange(S))[None]               # mask before adding s: (nm, S)
    for t in range(1, T):
        W = V.max(1)                                               # best over the current skill
        Wa = V.argmax(1)
        # switch into s2 from mask m' = m without s2 (only where s2 in m)
        sw = np.where(has, W[src] - penalty, NEG)
        stay = V
        use_sw = sw > stay
        NV = np.where(use_sw, sw, stay) + score[t][None]
        bm[t] = np.where(use_sw, src, masks[:, None])
        bs[t] = np.where(use_sw, Wa[src], np.arange(S)[None])
        V = NV
    m, s = np.unravel_index(int(np.argmax(V)), V.shape)
    out = np.zeros(T, np.int64)
    for t in range(T - 1, -1, -1):
        out[t] = s
        m, s = bm[t, m, s], bs[t, m, s]
    return out


def segment(score: np.ndarray, penalty: float, unique: bool = True) -> np.ndarray:
    """Skill index per step, (T,) int64, maximising the penalised score (module docstring)."""
    score = np.asarray(score, np.float64)
    if score.ndim != 2 or score.shape[0] == 0:
        raise ValueError(f"score must be (T > 0, S), got {score.shape}")
    if penalty < 0:
        raise ValueError(f"switch penalty must be >= 0, got {penalty}")
    return _unique(score, penalty) if unique else _sticky(score, penalty)


def ordered(score: np.ndarray, penalty: float = 0.0) -> np.ndarray:
    """Position per step, (T,) int64 in 0..K-1, non-decreasing from 0 in steps of one, maximising
    ``sum_t score[t, k_t] - penalty * #switches`` -- the alignment of a demonstration to a KNOWN
    order of K skills (``score``'s columns, in that order); it may end before the last one (an
    episode whose expert stopped early)."""
    score = np.asarray(score, np.float64)
    if score.ndim != 2 or score.shape[0] == 0 or score.shape[1] == 0:
        raise ValueError(f"score must be (T > 0, K > 0), got {score.shape}")
    T, K = score.shape
    V = np.full(K, -np.inf)
    V[0] = score[0, 0]
    adv = np.zeros((T, K), bool)   # adv[t, k]: step t entered position k from k - 1
    for t in range(1, T):
        move = np.concatenate([[-np.inf], V[:-1] - penalty])
        adv[t] = move > V
        V = np.maximum(V, move) + score[t]
    out = np.zeros(T, np.int64)
    k = int(np.argmax(V))
    for t in range(T - 1, -1, -1):
        out[t] = k
        if adv[t, k]:
            k -= 1
    return out


def reward_segments(length: int, boundaries) -> np.ndarray:
    """Segment index per step, (T,) int64, cut where the environment's per-subtask reward says a
    subtask was done: ``boundaries`` are the steps whose action completed one (the data's
    ``skill_boundaries``), so step t belongs to segment ``#{b in boundaries : b < t}`` -- the
    rewarded step ends its segment, the step after it begins the next."""
    b = np.asarray(boundaries, np.int64).reshape(-1)
    if length <= 0:
        raise ValueError(f"length must be > 0, got {length}")
    if len(b) and (b.min() < 0 or b.max() >= length or np.any(np.diff(b) <= 0)):
        raise ValueError(f"boundaries must be strictly increasing steps in [0, {length}), got {b.tolist()}")
    return np.searchsorted(b, np.arange(length), side="left").astype(np.int64)


def name_segments(score: np.ndarray, seg: np.ndarray) -> np.ndarray:
    """Skill per segment, (n_segments,) int64: the assignment of distinct skills to the segments
    that maximises the sum of their mean per-step scores (each subtask is done once;
    :func:`scipy.optimize.linear_sum_assignment`).  ``seg``: segment index per step
    (:func:`reward_segments`); at most as many segments as skills."""
    from scipy.optimize import linear_sum_assignment

    score, seg = np.asarray(score, np.float64), np.asarray(seg, np.int64)
    n = int(seg.max()) + 1
    if n > score.shape[1]:
        raise ValueError(f"{n} segments but only {score.shape[1]} skills to name them")
    mean = np.stack([score[seg == i].mean(0) for i in range(n)])
    rows, cols = linear_sum_assignment(mean, maximize=True)
    return cols[np.argsort(rows)].astype(np.int64)


def decode(score: np.ndarray, method: str, penalty: float) -> np.ndarray:
    """``method``: ``argmax`` (per step), ``sticky`` or ``segment`` (each skill once)."""
    if method == "argmax":
        return np.asarray(score).argmax(1).astype(np.int64)
    if method in ("sticky", "segment"):
        return segment(score, penalty, unique=method == "segment")
    raise ValueError(f"unknown sequence decoding {method!r} (allowed: argmax, sticky, segment)")
