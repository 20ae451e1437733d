"""OnIS at deployment (the paper's Algorithm 2) as a :class:`BatchPolicy`.

All modules are frozen.  For each environment:

1. the demonstration gives a skill sequence once, at reset (``demo_skills(spec)``: S-OnIS
   Phi_enc of the eval task's video demonstration or of its language instruction);
2. at every step t, the semantic skill decoder Phi_dec(s_start, s_t, z_t) decides whether the
   current skill is done; if so the next skill of the sequence starts and s_start <- s_t;
3. the dynamics embedding h_t = psi_enc(tau_t) from the last H0 (s, a) pairs (the first
   state with zero actions before the episode has H0 steps, as in training);
4. a_t = pi_tr(s_t, z_t, h_t).

Skill switching fires on the decoder's rising edge (its training labels are 1 on the +-w
steps around a change, so it stays on for several steps) and only after ``min_steps`` in
the current skill; the last skill of the sequence is kept to the end.
"""
from __future__ import annotations

from typing import Callable, Sequence

import numpy as np
import torch

from onis.dynamics.sampling import subtrajectories
from onis.dynamics.train import TransferModel

from .harness import BatchPolicy, EpisodeSpec


class OnISPolicy(BatchPolicy):
    def __init__(self, transfer: TransferModel, decoder, skill_set: np.ndarray,
                 demo_skills: Callable[[EpisodeSpec], Sequence[int]], threshold: float = 0.5,
                 min_steps: int = 10):
        self.tr, self.dec = transfer, decoder
        self.skill_set = torch.as_tensor(np.asarray(skill_set, np.float32))
        self.demo_skills, self.threshold, self.min_steps = demo_skills, threshold, min_steps
        for m in (self.tr.encoder, self.tr.policy, self.dec):
            m.eval()

    def reset(self, envs, specs):
        self.seq = [list(self.demo_skills(sp)) for sp in specs]
        if any(len(s) == 0 for s in self.seq):
            raise ValueError("a demonstration gave an empty skill sequence")
        n = len(envs)
        self.k = np.zeros(n, dtype=np.int64)            # index into each skill sequence
        self.s_start: list = [None] * n
        self.in_skill = np.zeros(n, dtype=np.int64)
        self.fired = np.zeros(n, dtype=bool)
        self.hist_s: list[list] = [[] for _ in range(n)]
        self.hist_a: list[list] = [[] for _ in range(n)]
        self.trace: list[list[dict]] = [[] for _ in range(n)]

    def current_skills(self) -> np.ndarray:
        return np.array([s[k] for s, k in zip(self.seq, self.k)])

    @torch.no_grad()
    def act(self, obs, infos, alive):
        rows = np.flatnonzero(alive)
        out = np.zeros((len(obs), 4), dtype=np.float32)
        if len(rows) == 0:
            return out
        s = np.asarray(obs, np.float32)
        for r in rows:
            if self.s_start[r] is None:
                self.s_start[r] = s[r].copy()
        # 1) skill switching with the decoder
        z = self.skill_set[self.current_skills()[rows]]
        p = self.dec.prob(torch.as_tensor(np.stack([self.s_start[r] for r in rows])),
                          torch.as_tensor(s[rows]), z).numpy()
        for j, r in enumerate(rows):
            fire = p[j] > self.threshold
            if fire and not self.fired[r] and self.in_skill[r] >= self.min_steps \
                    and self.k[r] < len(self.seq[r]) - 1:
                self.k[r] += 1
                self.s_start[r] = s[r].copy()
                self.in_skill[r] = 0
            self.fired[r] = fire
        # 2) dynamics embedding from the last H0 (s, a) pairs
        cfg = self.tr.config
        taus = []
        for r in rows:
            S = np.asarray(self.hist_s[r] + [s[r]], np.float32)
            A = np.asarray(self.hist_a[r] + [np.zeros(4, np.float32)], np.float32)
            P = self.tr.norm(S)[:, : cfg.encoder_dims].astype(np.float32)
            taus.append(subtrajectories(P, A, np.array([len(S) - 1]), cfg.subtraj_len)[0])
        h = self.tr.encoder(torch.as_tensor(np.stack(taus))).z_q
        # 3) action from the skill transfer policy
        z = self.skill_set[self.current_skills()[rows]]
        a = self.tr.policy(torch.as_tensor(self.tr.norm(s[rows]).astype(np.float32)), z, h).clamp(-1, 1).numpy()
        for j, r in enumerate(rows):
            out[r] = a[j]
            self.hist_s[r].append(s[r])
            self.hist_a[r].append(a[j])
            self.in_skill[r] += 1
            self.trace[r].append({"skill": int(self.seq[r][self.k[r]]), "decoder_p": float(p[j]),
                                  "stage": int(infos[r]["stage"])})
        return out
