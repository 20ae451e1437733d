"""OnIS at deployment (the paper's Algorithm 2) as :class:`BatchPolicy` objects.

All modules are frozen.  Common to both variants (:class:`TransferActor`): the dynamics
embedding h_t = psi_enc(tau_t) from the last H0 (s, a) pairs (the first state with zero
actions before the episode has H0 steps, as in training) and a_t = pi_tr(s_t, z_t, h_t).

S-OnIS (:class:`OnISPolicy`):

1. the demonstration gives a skill sequence once, at reset (``demo_skills(spec)``:
   Phi_enc of the eval task's video demonstration, decoded as a sequence, or of its
   language instruction);
2. at every step t, the semantic skill decoder Phi_dec(s_start, s_t, z_t) decides whether
   the current skill is done; if so the next skill of the sequence starts and
   s_start <- s_t.  Phi_dec's training labels are 1 on the +-w steps around a change, so its
   output rises over several steps before the subtask is done: a switch fires when it has
   stayed above ``threshold`` for ``hold`` consecutive steps (once per such run; ``hold`` = 1
   is the rising edge, the literal Algorithm 2) and only after ``min_steps`` in the current
   skill; the last skill is kept to the end.

U-OnIS (:class:`UOnISPolicy`): its encoder reads the demonstration *and the recent states*
(``theta_l(Phi_L(l), s_{t-H:t})`` for language, the argmax over the instruction set of
``sim(z, theta_v(Phi_V(v), s_{t-H:t}))`` for video), so the skill z_t is inferred online at
every step from the agent's own last H states; its code vector conditions pi_tr.
"""
from __future__ import annotations

from typing import Callable, Mapping, Sequence

import numpy as np
import torch

from onis.dynamics.train import TransferModel

from onis.skills.switching import HeldCodes, SkillSwitch

from .harness import BatchPolicy, EpisodeSpec


class TransferActor(BatchPolicy):
    """psi_enc + pi_tr over a batch of environments; subclasses choose z_t."""

    def __init__(self, transfer: TransferModel):
        self.tr = transfer
        for m in (self.tr.encoder, self.tr.policy, self.tr.decoder):
            m.eval()

    def _reset_history(self, n: int) -> None:
        de = self.tr.config.dynamics_encoder
        self._h0, self._d = de.subtraj_len, de.input_dims
        # tau_t of every env, unnormalised: its last H0 (s[:d], a) pairs, the first state with zero
        # actions before the episode has H0 steps (set at the env's first step)
        self._win = np.zeros((n, self._h0, self._d + 4), np.float32)
        self._started = np.zeros(n, bool)
        self.trace: list[list[dict]] = [[] for _ in range(n)]

    def _skills(self, rows: np.ndarray, s: np.ndarray, infos) -> tuple[torch.Tensor, np.ndarray, list[dict]]:
        """z_t for the live rows: (skill vectors, skill ids, extra trace fields per row)."""
        raise NotImplementedError

    @torch.inference_mode()   # no autograd state per op: the cheapest inference torch has
    def act(self, obs, infos, alive):
        rows = np.flatnonzero(alive)
        out = np.zeros((len(obs), 4), dtype=np.float32)
        if len(rows) == 0:
            return out
        s = np.asarray(obs, np.float32)
        z, skills, extra = self._skills(rows, s, infos)
        a, codes = self._actions(rows, s, z)
        out[rows] = a
        for j, r in enumerate(rows):
            self.trace[r].append({"skill": int(skills[j]), "dynamics_code": int(codes[j]),
                                  "stage": int(infos[r]["stage"]), **extra[j]})
        return out

    def _taus(self, rows: np.ndarray, s: np.ndarray) -> np.ndarray:
        """tau_t of each row, normalised as in training (onis.dynamics.sampling.subtrajectories
        on the episode so far): steps t-H0 .. t-1, padded with the first state and zero actions."""
        d = self._d
        new = rows[~self._started[rows]]
        if len(new):
            self._win[new, :, :d] = s[new, None, :d]
            self._win[new, :, d:] = 0.0
            self._started[new] = True
        taus = self._win[rows]
        taus[..., :d] = (taus[..., :d] - self.tr.state_mean[:d]) / self.tr.state_std[:d]
        return taus

    def _record(self, rows: np.ndarray, s: np.ndarray, a: np.ndarray) -> None:
        """The step's (s_t, a_t) of each row into its tau window."""
        d = self._d
        self._win[rows, :-1] = self._win[rows, 1:]
        self._win[rows, -1, :d] = s[rows, :d]
        self._win[rows, -1, d:] = a

    @torch.no_grad()
    def _actions(self, rows: np.ndarray, s: np.ndarray, z: torch.Tensor) -> tuple[np.ndarray, np.ndarray]:
        """a_t for the given rows; returns (actions, dynamics code or -1 without VQ)."""
        taus = self._taus(rows, s)
        out = self.tr.encoder(torch.as_tensor(taus))
        a = self.tr.policy(torch.as_tensor(self.tr.norm(s[rows]).astype(np.float32)), z, out.z_q)
        a = a.clamp(-1, 1).cpu().numpy()
        codes = out.indices.cpu().numpy()   # -1 where h is continuous (dynamics_encoder.vq: false)
        self._record(rows, s, a)
        return a, codes


class TrueSkillPolicy(TransferActor):
    """The ceiling of Tables 1/2: pi_tr given the TRUE current subtask's skill at every step,
    switched the moment the environment reports the subtask done (its ``stage``): no
    demonstration, no skill encoder, no skill decoder -- what the controller does with
    perfect skills.  ``skill_of`` maps a subtask name to its row of ``skill_set``."""

    def __init__(self, transfer: TransferModel, skill_set: np.ndarray, skill_of: Mapping[str, int]):
        super().__init__(transfer)
        self.skill_set = torch.as_tensor(np.asarray(skill_set, np.float32))
        self.skill_of = dict(skill_of)

    def reset(self, envs, specs):
        self.subtasks = [tuple(env.subtasks) for env in envs]
        missing = sorted({s for t in self.subtasks for s in t} - set(self.skill_of))
        if missing:
            raise ValueError(f"no true skill for the subtasks {missing}")
        self._reset_history(len(envs))

    def _skills(self, rows, s, infos):
        idx = np.array([self.skill_of[t[min(int(infos[r]["stage"]), len(t) - 1)]]
                        for r in rows for t in (self.subtasks[r],)], np.int64)
        return self.skill_set[torch.as_tensor(idx)], idx, [{} for _ in rows]


class OnISPolicy(TransferActor):
    """S-OnIS: a skill sequence from the demonstration, switched by the skill decoder."""

    def __init__(self, transfer: TransferModel, decoder, skill_set: np.ndarray,
                 demo_skills: Callable[[EpisodeSpec], Sequence[int]], threshold: float = 0.5,
                 min_steps: int = 10, hold: int = 1):
        super().__init__(transfer)
        self.switch = SkillSwitch(decoder, threshold, min_steps, hold)
        self.skill_set = torch.as_tensor(np.asarray(skill_set, np.float32))
        self.demo_skills = demo_skills

    def reset(self, envs, specs):
        self.seq = [list(self.demo_skills(sp)) for sp in specs]
        if any(len(s) == 0 for s in self.seq):
            raise ValueError("a demonstration gave an empty skill sequence")
        n = len(envs)
        self._seq = np.zeros((n, max(len(s) for s in self.seq)), np.int64)   # the sequences, padded
        for r, sq in enumerate(self.seq):
            self._seq[r, :len(sq)] = sq
        self._last = np.array([len(s) - 1 for s in self.seq], np.int64)
        self.k = np.zeros(n, dtype=np.int64)            # index into each skill sequence
        self._has_start = np.zeros(n, bool)
        self.switch.reset(n)
        self._reset_history(n)

    def current_skills(self) -> np.ndarray:
        return self._seq[np.arange(len(self.k)), self.k]

    def _skills(self, rows, s, infos):
        new = rows[~self._has_start[rows]]
        self.switch.start(new, s)
        self._has_start[new] = True
        # skill switching with the decoder; the last skill of the sequence is kept to the end
        z = self.skill_set[self.current_skills()[rows]]
        p, switch = self.switch.step(rows, s, z, can=self.k[rows] < self._last[rows])
        self.k[switch] += 1
        skills = self.current_skills()[rows]
        k = self.k[rows]
        return self.skill_set[skills], skills, [{"decoder_p": float(x), "k": int(kk)} for x, kk in zip(p, k)]


class UOnISPolicy(TransferActor):
    """U-OnIS: the skill inferred online from the demonstration context and the last H states.

    ``context(spec)`` returns ``("language", text_embedding (Dt,))`` or
    ``("video", (video_tokens (n, Dv), candidate_texts (M, Dt)))``.
    """

    def __init__(self, transfer: TransferModel, model, context: Callable[[EpisodeSpec], tuple], decoder=None,
                 threshold: float = 0.5, min_steps: int = 10, hold: int = 1, env_rewards: bool = False):
        super().__init__(transfer)
        self.model = model.eval()
        self.context = context
        self.codebook = self.model.vq.codebook.weight.detach()
        # held codes (ours, ``evaluation.u_onis_codes: held``): with a decoder, a code is kept while
        # Phi_dec says its skill goes on (the S-OnIS switching rule); then the next code is taken
        self.held = None if decoder is None else HeldCodes(SkillSwitch(decoder, threshold, min_steps, hold), self.codebook)
        # the validation's true skills of a model trained with hold: reward re-infer the code where the
        # environment rewards a subtask (its stage counter), as the labels do; deployment has no reward
        self.env_rewards = bool(env_rewards) and getattr(model, "hold", "step") == "reward"
        if self.held is None and not self.env_rewards and getattr(model, "hold", "step") == "reward":
            raise ValueError("a U-OnIS trained with hold: reward needs evaluation.u_onis_codes: held (the decoder "
                             "ends its skills; no reward is seen at deployment)")

    def reset(self, envs, specs):
        self.ctx = [self.context(sp) for sp in specs]
        self._reset_history(len(envs))
        # each env's context stacked once: (env, ...) tensors indexed by the live rows
        self._lang = np.array([c[0] == "language" for c in self.ctx])
        lang, vid = np.flatnonzero(self._lang), np.flatnonzero(~self._lang)
        self._pos = np.zeros(len(self.ctx), np.int64)   # each env's row in its modality's stack
        self._pos[lang], self._pos[vid] = np.arange(len(lang)), np.arange(len(vid))
        self._text = torch.stack([torch.as_tensor(self.ctx[r][1]) for r in lang]) if len(lang) else None
        self._video = torch.stack([torch.as_tensor(self.ctx[r][1][0]) for r in vid]) if len(vid) else None
        self._cands = torch.stack([torch.as_tensor(self.ctx[r][1][1]) for r in vid]) if len(vid) else None
        self._swin = None    # (n, H, S): each env's last H states, the current one last
        self._code = None
        if self.held is not None:
            self.held.reset(len(envs))

    def _windows(self, rows, s) -> np.ndarray:
        """The last H states of each row, now included (before H steps: the first state repeated)."""
        H = self.model.H
        if self._swin is None:
            self._swin = np.zeros((len(self.ctx), H, s.shape[1]), np.float32)
            self._seen = np.zeros(len(self.ctx), bool)
        new, old = rows[~self._seen[rows]], rows[self._seen[rows]]
        self._swin[old, :-1] = self._swin[old, 1:]
        self._swin[old, -1] = s[old]
        self._swin[new] = s[new, None]
        self._seen[new] = True
        return self._swin[rows]

    @torch.no_grad()
    def _codes(self, rows, s, due: np.ndarray | None = None) -> np.ndarray:
        """theta's codes of ``rows`` (every row's window is advanced; only the ``due`` ones are
        encoded, the others get 0)."""
        W = self._windows(rows, s)
        if due is None:
            return self._codes_of(rows, W)
        out = np.zeros(len(rows), np.int64)
        if due.any():
            out[due] = self._codes_of(rows[due], W[due])
        return out

    def _codes_of(self, rows, W) -> np.ndarray:
        W = self.model.norm_states(torch.as_tensor(W))
        codes = np.zeros(len(rows), np.int64)
        lang = np.flatnonzero(self._lang[rows])
        if len(lang):
            text = self._text[torch.as_tensor(self._pos[rows[lang]])]
            codes[lang] = self.model.z_l(text, W[torch.as_tensor(lang)]).indices.cpu().numpy()
        vid = np.flatnonzero(~self._lang[rows])
        if len(vid):
            at = torch.as_tensor(self._pos[rows[vid]])
            Wv = W[torch.as_tensor(vid)]
            cand, vecs = self.model.candidates(self._cands[at], Wv)
            zv = torch.nn.functional.normalize(self.model.z_v(self._video[at], Wv), dim=-1)
            best = (zv[:, None] * torch.nn.functional.normalize(vecs, dim=-1)).sum(-1).argmax(1)
            codes[vid] = cand[torch.arange(len(vid)), best].cpu().numpy()
        return codes

    def _online(self, rows, s, infos, need: np.ndarray | None = None) -> np.ndarray:
        """theta's code of each row: inferred from its last H states at every step (``hold: step``,
        Algorithm 2 as written; ``reward``: the held codes start from these; ``need``: only those rows
        are read, the others get 0) or at every H-th step of the episode and kept in between (``horizon``)."""
        horizon = getattr(self.model, "hold", "step") == "horizon"
        if not (horizon or self.env_rewards):
            return self._codes(rows, s, need)
        if self._code is None:
            self._code = np.zeros(len(self.ctx), np.int64)
            self._t = np.zeros(len(self.ctx), np.int64)
            self._stage = np.full(len(self.ctx), -1, np.int64)
        if horizon:
            due = self._t[rows] % int(self.model.H) == 0
        else:   # env_rewards: at the start and after every subtask the environment rewards
            stage = np.array([int(infos[r]["stage"]) for r in rows], np.int64)
            due = stage != self._stage[rows]
            self._stage[rows] = stage
        codes = self._codes(rows, s, due)   # only the due rows are encoded
        self._code[rows[due]] = codes[due]
        self._t[rows] += 1
        return self._code[rows]

    def _skills(self, rows, s, infos):
        if self.held is None:
            codes = self._online(rows, s, infos)
            return self.codebook[torch.as_tensor(codes)], codes, [{} for _ in rows]
        p = self.held.release(rows, s)
        # theta is read only where no code is held (every row's window still advances)
        cur = self.held.take(rows, self._online(rows, s, infos, need=self.held.held[rows] < 0), s)
        return self.codebook[torch.as_tensor(cur)], cur, [{"decoder_p": float(x)} for x in p]
