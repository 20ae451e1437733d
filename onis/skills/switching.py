"""Skill switching by the semantic skill decoder Phi_dec (Algorithm 2, ``alg:deployment_uonis``),
for a batch of environments or one recorded demonstration.

* :class:`SkillSwitch`: a skill is done when Phi_dec(s_start, s_t, z_t) has stayed above
  ``threshold`` for ``hold`` consecutive steps (once per such run; ``hold`` = 1 is the rising
  edge, the literal Algorithm 2) and the skill has run ``min_steps``; then s_start <- s_t.
  S-OnIS moves to the next skill of its sequence (``onis.evaluate.onis_policy.OnISPolicy``).
* :class:`HeldCodes` (U-OnIS, ``evaluation.u_onis_codes: held``; ours): the code theta gives is
  held while Phi_dec says its skill goes on; once Phi_dec ends it, the next code theta gives that
  differs from the ended one is held (from that step on, s_start = its state).
"""
from __future__ import annotations

import numpy as np
import torch


class SkillSwitch:
    """Phi_dec's switching rule for a batch of environments (module docstring): a skill is done
    when Phi_dec(s_start, s_t, z_t) has stayed above ``threshold`` for ``hold`` consecutive steps
    (once per such run) and the skill has run ``min_steps``."""

    def __init__(self, decoder, threshold: float = 0.5, min_steps: int = 10, hold: int = 1):
        if int(hold) < 1:
            raise ValueError(f"hold must be >= 1 (got {hold})")
        self.dec = decoder
        if hasattr(decoder, "eval"):
            decoder.eval()
        self.threshold, self.min_steps, self.hold = threshold, min_steps, int(hold)

    def reset(self, n: int) -> None:
        self.s_start: np.ndarray | None = None          # (n, S): the state where each current skill began
        self.in_skill = np.zeros(n, dtype=np.int64)
        self.above = np.zeros(n, dtype=np.int64)        # consecutive steps with Phi_dec above the threshold
        self.n = n

    def start(self, rows: np.ndarray, s: np.ndarray) -> None:
        """A skill begins at the current state of ``rows``."""
        if self.s_start is None:
            self.s_start = np.zeros((self.n, s.shape[1]), np.float32)
        self.s_start[rows] = s[rows]
        self.in_skill[rows] = 0

    def step(self, rows: np.ndarray, s: np.ndarray, z: torch.Tensor, can: np.ndarray | None = None):
        """Phi_dec on the current skills ``z`` of ``rows``; returns (its outputs, the rows whose skill is
        done -- only where ``can`` -- which start their next skill here)."""
        p = self.dec.prob(torch.as_tensor(self.s_start[rows]), torch.as_tensor(s[rows]), z).cpu().numpy()
        above = np.where(p > self.threshold, self.above[rows] + 1, 0)
        self.above[rows] = above
        ok = (above == self.hold) & (self.in_skill[rows] >= self.min_steps)
        done = rows[ok if can is None else ok & can]
        self.start(done, s)
        self.in_skill[rows] += 1
        return p, done


class HeldCodes:
    """U-OnIS's held codes over a batch (module docstring); ``codebook`` (K, D) gives Phi_dec its z."""

    def __init__(self, switch: SkillSwitch, codebook: torch.Tensor):
        self.switch, self.codebook = switch, codebook

    def reset(self, n: int) -> None:
        self.switch.reset(n)
        self.held = np.full(n, -1, np.int64)   # the held code (-1: none, follow theta's codes)
        self.done = np.full(n, -1, np.int64)   # the code whose skill Phi_dec ended last

    def step(self, rows: np.ndarray, codes: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """theta's ``codes`` of ``rows`` at states ``s`` (all envs' rows) -> (the codes in force, Phi_dec's outputs)."""
        p = self.release(rows, s)
        return self.take(rows, codes, s), p

    def release(self, rows: np.ndarray, s: np.ndarray) -> np.ndarray:
        """Phi_dec on the held skills of ``rows``; those it ends are let go. Its outputs (0 where none
        is held); afterwards ``self.held[rows] < 0`` marks the rows that need theta's code."""
        p = np.zeros(len(rows), np.float32)
        j = np.flatnonzero(self.held[rows] >= 0)
        if len(j):
            held = rows[j]
            p[j], ended = self.switch.step(held, s, self.codebook[torch.as_tensor(self.held[held])])
            self.done[ended] = self.held[ended]
            self.held[ended] = -1
        return p

    def take(self, rows: np.ndarray, codes: np.ndarray, s: np.ndarray) -> np.ndarray:
        """After :meth:`release`: theta's ``codes`` (read where no code is held) -> the codes in force."""
        # a row without a held code holds theta's code as soon as it differs from the ended one
        j = np.flatnonzero((self.held[rows] < 0) & (codes != self.done[rows]))
        take = rows[j]
        self.held[take] = codes[j]
        self.switch.start(take, s)
        self.switch.above[take] = 0
        return np.where(self.held[rows] >= 0, self.held[rows], codes)


def held_sequence(switch: SkillSwitch, codebook: torch.Tensor, codes: np.ndarray, states: np.ndarray) -> np.ndarray:
    """:class:`HeldCodes` along one recorded episode: theta's per-step ``codes`` (T,) at ``states``
    (T, S) -> the codes in force at each step (what deployment would hold on these states)."""
    h = HeldCodes(switch, codebook)
    h.reset(1)
    row = np.zeros(1, np.int64)
    states = np.asarray(states, np.float32)
    return np.array([int(h.step(row, np.asarray(codes[t:t + 1]), states[t:t + 1])[0][0]) for t in range(len(codes))],
                    np.int64)
