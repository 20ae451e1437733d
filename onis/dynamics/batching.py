"""Batches of Algorithm 1, drawn from flat arrays by index arithmetic (no per-episode loop).

All episodes are concatenated once (``S``, ``A``, ``Z`` with episode offsets); a batch is

* rows: episode ``e ~ P(e) ∝ T_e`` (every train step equally likely), step ``t ~ U[0, T_e)``,
  the positive partner ``t'`` of the dynamics contrast (:class:`~onis.dynamics.sampling.PairSampler`
  rules, vectorised over episodes of different lengths);
* ``tau`` / ``tau_pos``: the H0 steps before t / t' (``subtrajectories``: before the episode
  start, the first state and a zero action);
* ``s, z, a`` at t; the inverse-dynamics transitions i -> i+1 inside tau_t with their mask.

Actions: ``tau`` / ``tau_pos`` and psi_dec's targets ``rec_a`` hold the EXECUTED actions (what moved
the arm; with DART, the expert's plus the noise), ``a`` the recorded expert action (pi_tr's label).
At deployment tau holds the policy's own actions, which are what it executes.

:func:`reference_batch` builds the same arrays row by row from the same draws (the test's
reference); :meth:`FlatBatcher.draw` makes the draws.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .sampling import PAIR_STRATEGIES, subtrajectories


@dataclass
class Draws:
    episode: np.ndarray   # (B,) episode index
    t: np.ndarray         # (B,) step in the episode
    t_pos: np.ndarray     # (B,) positive partner step


def partners(t: np.ndarray, T: np.ndarray, strategy: str, n: int, rng: np.random.Generator) -> np.ndarray:
    """PairSampler.partner, vectorised over per-row episode lengths ``T``."""
    if strategy not in PAIR_STRATEGIES:
        raise ValueError(f"unknown positive-pair strategy {strategy!r}; choose one of {list(PAIR_STRATEGIES)}")
    if strategy == "fixed":
        if np.any(T <= n):
            raise ValueError(f"an episode of {int(T.min())} steps is too short for Fixed+-{n}")
        up = t + n
        return np.where(up < T, up, t - n)
    if np.any(T < 2):
        raise ValueError("an episode needs at least 2 steps for a positive pair")
    if strategy == "random":
        lo, hi = np.maximum(t - n, 0), np.minimum(t + n, T - 1)
    else:
        lo, hi = np.zeros_like(t), T - 1
    k = lo + np.floor(rng.random(len(t)) * (hi - lo)).astype(np.int64)   # uniform over hi - lo values ...
    return np.where(k >= t, k + 1, k)                                    # ... mapped onto [lo, hi] without t


class FlatBatcher:
    """Flat copies of the episodes (states normalised) and vectorised batch assembly."""

    def __init__(self, states: list[np.ndarray], actions: list[np.ndarray], skills: list[np.ndarray],
                 encoder_dims: int, h0: int, strategy: str = "episode", n: int = 10,
                 executed: list[np.ndarray] | None = None):
        self.lengths = np.array([len(s) for s in states], np.int64)
        self.offsets = np.concatenate([[0], np.cumsum(self.lengths)[:-1]]).astype(np.int64)
        self.p = self.lengths / self.lengths.sum()
        self.S = np.concatenate(states).astype(np.float32)
        self.A = np.concatenate(actions).astype(np.float32)
        self.X = self.A if executed is None else np.concatenate(executed).astype(np.float32)
        self.Z = np.concatenate(skills).astype(np.float32)
        self.P = self.S[:, :encoder_dims]
        self.h0, self.strategy, self.n = int(h0), strategy, int(n)

    def draw(self, batch: int, rng: np.random.Generator) -> Draws:
        e = rng.choice(len(self.lengths), size=batch, p=self.p)
        T = self.lengths[e]
        t = np.floor(rng.random(batch) * T).astype(np.int64)
        return Draws(e, t, partners(t, T, self.strategy, self.n, rng))

    def _tau(self, e: np.ndarray, t: np.ndarray) -> np.ndarray:
        i = t[:, None] - self.h0 + np.arange(self.h0)[None]       # steps t-h0 .. t-1
        before = i < 0
        g = self.offsets[e][:, None] + np.maximum(i, 0)           # global rows (step 0 before the start)
        a = np.where(before[..., None], 0.0, self.X[g]).astype(np.float32)
        return np.concatenate([self.P[g], a], axis=-1)

    def batch(self, d: Draws) -> dict[str, np.ndarray]:
        e, t = d.episode, d.t
        T, off = self.lengths[e], self.offsets[e]
        g = off + t
        i = t[:, None] - self.h0 + np.arange(self.h0)[None]       # transitions i -> i+1 inside tau_t
        ic = off[:, None] + np.clip(i, 0, T[:, None] - 1)
        i1 = off[:, None] + np.clip(i + 1, 0, T[:, None] - 1)
        return {"tau": self._tau(e, t), "tau_pos": self._tau(e, d.t_pos), "s": self.S[g], "z": self.Z[g],
                "a": self.A[g], "rec_s": self.S[ic], "rec_s1": self.S[i1], "rec_a": self.X[ic], "rec_mask": i >= 0}

    def sample(self, batch: int, rng: np.random.Generator) -> dict[str, np.ndarray]:
        return self.batch(self.draw(batch, rng))


def reference_batch(states, actions, skills, encoder_dims: int, h0: int, d: Draws,
                    executed=None) -> dict[str, np.ndarray]:
    """The same batch, one row at a time with :func:`subtrajectories` (the definition)."""
    out = {k: [] for k in ("tau", "tau_pos", "s", "z", "a", "rec_s", "rec_s1", "rec_a", "rec_mask")}
    executed = actions if executed is None else executed
    for e, t, tp in zip(d.episode, d.t, d.t_pos):
        S, A, Z, X = (np.asarray(x[e], np.float32) for x in (states, actions, skills, executed))
        T, P = len(S), S[:, :encoder_dims]
        out["tau"].append(subtrajectories(P, X, np.array([t]), h0)[0])
        out["tau_pos"].append(subtrajectories(P, X, np.array([tp]), h0)[0])
        out["s"].append(S[t]); out["z"].append(Z[t]); out["a"].append(A[t])
        i = t - h0 + np.arange(h0)
        out["rec_s"].append(S[np.clip(i, 0, T - 1)]); out["rec_s1"].append(S[np.clip(i + 1, 0, T - 1)])
        out["rec_a"].append(X[np.clip(i, 0, T - 1)]); out["rec_mask"].append(i >= 0)
    return {k: np.stack(v) for k, v in out.items()}
