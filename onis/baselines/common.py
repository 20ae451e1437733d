"""Shared pieces of the baselines (paper Sec. 4.2, Appendix B.2): training data, windows,
the CLIP conditioning, and the batch policy every baseline acts through.

Conventions (same training data and CLIP backbone as OnIS):

* **Training data**: every TRAIN episode of the index (all dynamics configs), its
  episode-level instruction ``ep.instruction`` and its video, the episode's CLIP frame
  embeddings (``emb_cfg<c>.h5``); with ``baselines.prefixes`` (ours) also its k-subtask prefixes
  (:func:`load_train_set`).
* **CLIP conditioning** ``c``: language = ``Phi_L(l)``, the backbone's normalised text
  embedding of the instruction; video = ``Phi_V(v)``, the normalised mean of the video's
  frame embeddings (:func:`video_embedding`; ``baselines.video_tokens`` > 1: that many ordered
  chunk means, concatenated, so that the context tells the order of the subtasks).  At
  evaluation the video is the eval task's demonstration cut at its K-th subtask
  (``onis.evaluate.demos``) and the language the episode instruction of the K subtasks, as for OnIS.
* **Rewards from subtask progress** (DT, Multi-DT): ``r_t = 1/K`` when action t completes
  a subtask; the return-to-go ``R_t = (n_completed - subtask_ids[t]) / K`` is the fraction
  of the task still to do (1 at the start of an expert episode, 0 after the last subtask).
  At evaluation ``R_t = 1 - n_completed_t / K`` from the env's counter.
* States are standardised with the train data's mean / std (stored in the checkpoint).
"""
from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np
import torch

from onis.constants import MODALITIES
from onis.params import VIDEO_PAIRINGS
from onis.evaluate.harness import BatchPolicy, EpisodeSpec
from onis.utils.device import current as current_device, generator as torch_generator

log = logging.getLogger(__name__)


def video_embedding(frame_emb: np.ndarray, n_tokens: int = 1) -> np.ndarray:
    """Phi_V(v): the normalised mean of a video's frame embeddings (D,); ``n_tokens > 1``
    (``baselines.video_tokens``, ours): the video cut into that many contiguous chunks in order,
    each chunk's normalised mean, concatenated (n_tokens D,) (:func:`onis.clip.embed.video_tokens`)."""
    from onis.clip.embed import video_tokens

    return video_tokens(np.asarray(frame_emb, np.float32), int(n_tokens)).reshape(-1)


def returns_to_go(subtask_ids: np.ndarray, n_completed: int, K: int) -> np.ndarray:
    """R_t = (n_completed - subtask_ids[t]) / K (see module docstring), float32 (T,)."""
    return ((int(n_completed) - np.asarray(subtask_ids, np.float32)) / float(K)).clip(0, 1).astype(np.float32)


@dataclass
class TrainSet:
    """Train episodes with their CLIP contexts."""

    states: list            # [(T, S) float32]
    actions: list           # [(T, A) float32]
    rtg: list               # [(T,) float32] returns-to-go from subtask progress
    instr: np.ndarray       # (E,) index into instructions
    video: np.ndarray       # (E, Dv) Phi_V of each episode's video
    instructions: list      # distinct train instructions (sorted)
    texts: np.ndarray       # (M, Dt) Phi_L of each
    backbone: str = ""
    executed: list | None = None   # [(T, A)] the actions sent to the env (DART; None: = actions): the
    #                                action HISTORIES read them, as at deployment; the labels stay `actions`
    video_tokens: int = 1          # chunks of each video (video_embedding)
    pairing: str = "episode"       # which train video conditions a sample (demonstrations)

    def context(self, modality: str) -> np.ndarray:
        """(E, D) the CLIP conditioning of each episode in ``modality``."""
        if modality == "language":
            return self.texts[self.instr]
        if modality == "video":
            return self.video
        raise ValueError(f"unknown modality {modality!r} (allowed: {list(MODALITIES)})")

    def demonstrations(self, modality: str, seed: int) -> Callable[[torch.Tensor], torch.Tensor]:
        """``ctx(e) -> (B, D)``: the conditioning a training sample of episode ``e`` reads in
        ``modality``.  ``self.pairing`` (``baselines.video_pairing``, ours) for video: ``episode``, the
        episode's own video; ``task``, the video of a train episode drawn at random among those of
        the same task and prefix (the same instruction; it may be the episode itself), as at
        evaluation, where the demonstration is another episode of the task than the one the policy
        acts in.  Instructions are the same within a task, so language is unaffected."""
        if self.pairing not in VIDEO_PAIRINGS:
            raise ValueError(f"video pairing {self.pairing!r} not one of {list(VIDEO_PAIRINGS)}")
        ctx = torch.as_tensor(self.context(modality))
        if modality != "video" or self.pairing == "episode":
            return lambda e: ctx[e]
        instr = torch.as_tensor(self.instr)
        order = torch.as_tensor(np.argsort(self.instr, kind="stable"))
        count = torch.bincount(instr, minlength=len(self.instructions))
        start = torch.cumsum(count, 0) - count
        gen = torch_generator(seed)

        def draw(e: torch.Tensor) -> torch.Tensor:
            g = instr[e]
            pick = (torch.rand(len(e), generator=gen) * count[g]).long().clamp(max=count[g] - 1)
            return ctx[order[start[g] + pick]]

        return draw

    def state_stats(self) -> tuple[np.ndarray, np.ndarray]:
        st = np.concatenate(self.states).astype(np.float64)
        std = st.std(0)
        return st.mean(0).astype(np.float32), np.where(std < 1e-6, 1.0, std).astype(np.float32)


def load_train_set(index_path: str, emb_paths: dict, backbone, max_episodes: int | None = None,
                   prefixes: bool = False, video_tokens: int = 1, pairing: str = "episode") -> TrainSet:
    """Every train episode of the index with its instruction embedding and video embedding;
    ``prefixes`` (``baselines.prefixes``, ours): also each episode's k-subtask prefixes, cut where
    the per-subtask reward says subtask k was done, with the instruction's first k clauses, the
    video up to the cut and the returns-to-go of a k-subtask task (:mod:`onis.data.prefixes`, as
    U-OnIS's ``skills.u_onis.prefixes``); ``video_tokens``: :func:`video_embedding`'s chunks;
    ``pairing``: :meth:`TrainSet.demonstrations`'."""
    from onis.clip.backbone import backbone_name
    from onis.clip.embed import Embeddings
    from onis.data.index import DatasetIndex
    from onis.data.prefixes import episode_views, instruction_prefix
    from onis.stage_io import emb_key

    idx = DatasetIndex(index_path)
    embs: dict = {}
    S, A, X, R, names, V = [], [], [], [], [], []
    try:
        for ep in idx:  # TRAIN episodes only
            key = emb_key(ep.kind, ep.config_id)
            if key not in embs:
                if key not in emb_paths:
                    raise ValueError(f"no embedding file for {key} among the inputs")
                embs[key] = Embeddings(emb_paths[key])
            d = ep.load(["states", "actions", "executed_actions", "subtask_ids", "skill_boundaries"])
            fe, fi = embs[key].frames(ep.key)
            for k, end in episode_views(len(d["states"]), d["skill_boundaries"], ep.K, prefixes):
                full = k == ep.K
                S.append(d["states"][:end].astype(np.float32))
                A.append(d["actions"][:end].astype(np.float32))
                X.append(d["executed_actions"][:end].astype(np.float32))
                R.append(returns_to_go(d["subtask_ids"][:end], ep.n_completed if full else k, ep.K if full else k))
                names.append(ep.instruction if full else instruction_prefix(ep.instruction, k))
                V.append(video_embedding(fe if full else fe[np.asarray(fi) < end], video_tokens))
            if max_episodes and len(S) >= max_episodes:
                break
    finally:
        for e in embs.values():
            e.close()
        idx.close()
    if not S:
        raise ValueError(f"no train episodes in {index_path}")
    instructions = sorted(set(names))
    with torch.no_grad():
        texts = backbone.encode_text(instructions).float().cpu().numpy().astype(np.float32)
    return TrainSet(S, A, R, np.array([instructions.index(n) for n in names]), np.stack(V), instructions, texts,
                    backbone_name(backbone), X, int(video_tokens), str(pairing))


class Steps:
    """All train steps in one padded array, for batched windows around any step.

    Each episode is stored as ``pad`` copies of its first state (zero actions) + its steps
    + ``pad`` copies of its last state (zero actions); ``valid`` marks real steps.  Row i
    of the step table is (episode, t); :meth:`window` gathers steps t+o for offsets o:
    ``a`` the recorded (label) actions, ``x`` the executed ones (action histories).
    """

    def __init__(self, ts: TrainSet, pad: int, mean: np.ndarray, std: np.ndarray):
        self.pad = pad
        s_blocks, a_blocks, x_blocks, r_blocks, v_blocks, t_blocks, rows, eps = [], [], [], [], [], [], [], []
        off = 0
        executed = ts.executed if ts.executed is not None else ts.actions
        for e, (s, a, x, r) in enumerate(zip(ts.states, ts.actions, executed, ts.rtg)):
            T = len(s)
            s = (s - mean) / std
            s_blocks.append(np.concatenate([np.repeat(s[:1], pad, 0), s, np.repeat(s[-1:], pad, 0)]))
            zeros = np.zeros((pad, a.shape[1]), np.float32)
            a_blocks.append(np.concatenate([zeros, a, zeros]))
            x_blocks.append(np.concatenate([zeros, x, zeros]))
            r_blocks.append(np.concatenate([np.full(pad, r[0]), r, np.zeros(pad)]).astype(np.float32))
            v_blocks.append(np.concatenate([np.zeros(pad), np.ones(T), np.zeros(pad)]).astype(bool))
            t_blocks.append(np.concatenate([np.zeros(pad), np.arange(T), np.full(pad, T - 1)]).astype(np.int64))
            rows.append(off + pad + np.arange(T))
            eps.append(np.full(T, e))
            off += T + 2 * pad
        self.s = torch.as_tensor(np.concatenate(s_blocks).astype(np.float32))
        self.a = torch.as_tensor(np.concatenate(a_blocks))
        self.x = torch.as_tensor(np.concatenate(x_blocks).astype(np.float32))
        self.rtg = torch.as_tensor(np.concatenate(r_blocks))
        self.valid = torch.as_tensor(np.concatenate(v_blocks))
        self.t = torch.as_tensor(np.concatenate(t_blocks))
        self.row = torch.as_tensor(np.concatenate(rows))
        self.ep = torch.as_tensor(np.concatenate(eps))

    def __len__(self) -> int:
        return int(self.row.shape[0])

    def window(self, idx: torch.Tensor, offsets: torch.Tensor) -> dict:
        """Steps t+o of rows ``idx`` for offsets in [-pad, pad]: s, a, x, rtg, valid, t (B, L, ...)."""
        if int(offsets.abs().max()) > self.pad:
            raise ValueError(f"offset beyond the padding ({self.pad})")
        p = self.row[idx][:, None] + offsets[None]
        return {"s": self.s[p], "a": self.a[p], "x": self.x[p], "rtg": self.rtg[p], "valid": self.valid[p], "t": self.t[p]}

    def sampler(self, batch: int, seed: int) -> Callable[[], torch.Tensor]:
        gen = torch_generator(seed)
        n = len(self)
        return lambda: torch.randint(0, n, (min(batch, n),), generator=gen)


class BaselinePolicy(BatchPolicy):
    """A baseline over a batch of environments: the CLIP conditioning of each env's
    demonstration at reset, the episode history, and ``_act(rows, s, infos)`` for the
    live rows (states standardised).  ``demo_of(spec)`` gives the episode's
    :class:`onis.evaluate.agent.DemoContext`; ``text_embed(str)`` embeds an instruction."""

    def __init__(self, model, modality: str, demo_of: Callable[[EpisodeSpec], object],
                 text_embed: Callable[[str], np.ndarray] | None = None):
        if modality not in MODALITIES:
            raise ValueError(f"unknown modality {modality!r}")
        self.model = model.eval()
        self.modality, self.demo_of, self.text_embed = modality, demo_of, text_embed
        self.video_tokens = int(getattr(model, "video_tokens", 1))   # set by the training stage / checkpoint
        self.mean = np.asarray(model.state_mean.cpu().numpy(), np.float32)
        self.std = np.asarray(model.state_std.cpu().numpy(), np.float32)

    def context(self, sp: EpisodeSpec) -> np.ndarray:
        d = self.demo_of(sp)
        if self.modality == "language":
            if self.text_embed is None:
                raise ValueError("a language baseline needs text_embed (the CLIP backbone)")
            return np.asarray(self.text_embed(d.instruction), np.float32)
        if d.frame_emb is None or len(d.frame_emb) == 0:
            raise ValueError("empty video demonstration")
        return video_embedding(d.frame_emb, self.video_tokens)

    def reset(self, envs, specs: Sequence[EpisodeSpec]):
        n = len(envs)
        self.ctx = torch.as_tensor(np.stack([self.context(sp) for sp in specs]))
        self.K = np.array([sp.K for sp in specs])
        # each env's episode so far, step t at index t (states standardised; the current step's
        # state and return-to-go are written before _act, its action after)
        T = max(int(e.max_steps) for e in envs) + 1
        self.states = np.zeros((n, T, len(self.mean)), np.float32)
        self.actions = np.zeros((n, T, 4), np.float32)
        self.returns = np.zeros((n, T), np.float32)
        self.t = np.zeros(n, np.int64)
        self._reset(n)

    def history(self, rows: np.ndarray, L: int) -> tuple[np.ndarray, np.ndarray]:
        """The last L (s, a) pairs before now of each row, padded as in :class:`Steps` (the first
        state, zero actions): states (B, L, S), actions (B, L, A)."""
        i = self.t[rows, None] - L + np.arange(L)[None]
        r = rows[:, None]
        S = self.states[r, np.maximum(i, 0)]          # index 0: the first state (now, at t = 0)
        A = np.where((i < 0)[..., None], np.float32(0.0), self.actions[r, np.maximum(i, 0)])
        return S, A

    def _reset(self, n: int) -> None:
        pass

    def _act(self, rows: np.ndarray, s: np.ndarray, rtg: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    @torch.inference_mode()
    def act(self, obs, infos, alive):
        rows = np.flatnonzero(alive)
        out = np.zeros((len(obs), 4), np.float32)
        if len(rows) == 0:
            return out
        s = ((np.asarray(obs, np.float32) - self.mean) / self.std).astype(np.float32)
        rtg = np.array([1.0 - float(infos[r].get("n_completed", 0)) / self.K[r] for r in rows], np.float32)
        t = self.t[rows]
        self.states[rows, t] = s[rows]
        self.returns[rows, t] = rtg
        a = np.clip(self._act(rows, s, rtg), -1.0, 1.0)
        out[rows] = a
        self.actions[rows, t] = a
        self.returns[rows, t] = rtg   # as the policy left it (Multi-DT: the return token it chose)
        self.t[rows] += 1
        return out


def save_checkpoint(path: str, kind: str, model, arch: dict, **extra) -> None:
    """A baseline's checkpoint: its family (``kind``), constructor arguments, weights and ``extra``."""
    from onis.train import save_checkpoint as save

    save(path, {"kind": kind, "arch": arch, "state_dict": model.state_dict(), **extra})


def load_checkpoint(path: str, kind: str, cls):
    ck = torch.load(path, map_location=current_device(), weights_only=False)
    if ck.get("kind") != kind:
        raise ValueError(f"{path}: not a {kind} checkpoint (kind {ck.get('kind')!r})")
    model = cls(**ck["arch"])
    # a checkpoint from before baselines.context_norm: its conditioning was not standardised (identity)
    model.load_state_dict({**{k: v for k, v in model.state_dict().items() if k in ("ctx_mean", "ctx_std")},
                           **ck["state_dict"]})
    model.video_tokens = int(ck.get("video_tokens", 1))
    return model.eval(), ck


class StateNorm(torch.nn.Module):
    """Mixin: the train data's state mean / std as buffers (saved with the model), and for a
    model that concatenates its CLIP conditioning to the state (``ctx_dim``), the conditioning's
    mean / std (:meth:`norm_ctx`; identity unless :meth:`set_ctx_norm`)."""

    def _init_norm(self, state_dim: int, init_args: dict, ctx_dim: int = 0) -> None:
        """Call at the end of ``__init__`` with ``locals()``: keeps the constructor
        arguments (``self.arch``, the checkpoint's ``arch``) and adds the buffers."""
        import inspect

        names = [n for n in inspect.signature(type(self).__init__).parameters if n != "self"]
        self.arch = {n: init_args[n] for n in names}
        self.register_buffer("state_mean", torch.zeros(state_dim))
        self.register_buffer("state_std", torch.ones(state_dim))
        if ctx_dim:
            self.register_buffer("ctx_mean", torch.zeros(ctx_dim))
            self.register_buffer("ctx_std", torch.ones(ctx_dim))

    def set_norm(self, mean: np.ndarray, std: np.ndarray) -> None:
        self.state_mean.copy_(torch.as_tensor(mean))
        self.state_std.copy_(torch.as_tensor(std))

    def set_ctx_norm(self, ctx: np.ndarray) -> None:
        """Standardise the conditioning per dimension by the train contexts ``ctx`` (E, C)
        (``baselines.context_norm``, ours): a unit CLIP embedding's components are ~C^-1/2, ~10x
        smaller than the standardised state's beside them in one input layer."""
        c = np.asarray(ctx, np.float64)
        std = c.std(0)
        self.ctx_mean.copy_(torch.as_tensor(c.mean(0), dtype=torch.float32))
        self.ctx_std.copy_(torch.as_tensor(np.where(std < 1e-6, 1.0, std), dtype=torch.float32))

    def norm_ctx(self, ctx: torch.Tensor) -> torch.Tensor:
        return (ctx - self.ctx_mean) / self.ctx_std
