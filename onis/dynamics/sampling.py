"""Sub-trajectories tau_t and positive pairs for the dynamics contrast (`equ:L_CON`).

tau_t = (s_{t-H0}, a_{t-H0}, ..., s_{t-1}, a_{t-1}): the H0 steps *before* t.  For t < H0
the missing steps are the episode's first state with a zero action (the deployment loop
starts with the same padding, Algorithm 2's empty queue).

Positive pairs come from one trajectory at two times t_j != t_k (paper Table
`table:temporal_contrastive`):

* ``fixed``  (Fixed+-N):  t_k = t_j + N or t_j - N (whichever lies in the episode),
* ``random`` (Random+-N): t_k uniform in [t_j - N, t_j + N] \\ {t_j},
* ``episode`` (Random+-T, the paper's default): t_k uniform over the whole episode.
"""
from __future__ import annotations

import numpy as np

from onis.constants import PAIR_STRATEGIES  # noqa: F401  (re-exported)



def subtrajectories(states: np.ndarray, actions: np.ndarray, t: np.ndarray, h0: int) -> np.ndarray:
    """tau_t for the steps ``t`` of one episode: (len(t), h0, s + a)."""
    T = len(states)
    pad_s = np.repeat(states[:1], h0, axis=0)
    pad_a = np.zeros((h0, actions.shape[1]), dtype=actions.dtype)
    s = np.concatenate([pad_s, states], 0)          # index i + h0 is step i
    a = np.concatenate([pad_a, actions], 0)
    t = np.asarray(t)
    if np.any((t < 0) | (t > T)):
        raise IndexError("sub-trajectory time out of range")
    idx = t[:, None] + np.arange(h0)[None]          # steps t-h0 .. t-1, shifted by h0
    return np.concatenate([s[idx], a[idx]], axis=-1)


class PairSampler:
    """Draw positive pairs (t_j, t_k) within one episode of length T."""

    def __init__(self, strategy: str = "episode", n: int = 10):
        if strategy not in PAIR_STRATEGIES:
            raise ValueError(f"unknown positive-pair strategy {strategy!r}; choose one of {list(PAIR_STRATEGIES)}")
        if n < 1:
            raise ValueError(f"positive-pair offset N = {n} must be >= 1")
        self.strategy, self.n = strategy, n

    def partner(self, t: np.ndarray, T: int, rng: np.random.Generator) -> np.ndarray:
        """A partner time != t for each t in [0, T); needs T > N for ``fixed``, T >= 2 otherwise."""
        t = np.asarray(t)
        if self.strategy == "fixed":
            if T <= self.n:
                raise ValueError(f"episode of {T} steps is too short for Fixed+-{self.n}")
            up = t + self.n
            return np.where(up < T, up, t - self.n)
        if T < 2:
            raise ValueError("an episode needs at least 2 steps for a positive pair")
        if self.strategy == "random":
            lo, hi = np.maximum(t - self.n, 0), np.minimum(t + self.n, T - 1)
        else:
            lo, hi = np.zeros_like(t), np.full_like(t, T - 1)
        k = rng.integers(lo, hi)               # uniform over hi - lo values ...
        return np.where(k >= t, k + 1, k)      # ... mapped onto [lo, hi] without t
