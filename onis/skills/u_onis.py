"""U-OnIS: semantic skills learned from episode-level instructions only.

Paper Sec. 3.2 (``eqn:uonis_semantic_skill_encoder_forward``, ``eqn:uonis_layer``,
``loss:unsup``, ``eqn:unsup_bc``) and Appendix B (table "Hyperparameters for U-OnIS"):

* ``theta_l = q o theta_l^c: (Phi_L(l), s_{t-H:t}) -> z_t``: a causal transformer (1 layer,
  4 heads) over the token sequence [Phi_L(l), s_{t-H+1}, ..., s_t]; its last output is
  vector-quantized (``onis.nn.VectorQuantizer``, K = 20 codes of dim 10, straight-through).
  It is trained by behaviour cloning ``L_BC = E ||a_t - f(s_t, z_l)||`` with the action
  reconstruction ``f = onis.nn.MLP`` (plus the VQ codebook/commitment term).
* ``theta_v: (Phi_V(v_{0:T'}), s_{t-H:t}) -> z_v``: the same architecture over
  [video tokens, states]; ``Phi_V(v_{0:T'})`` is the demonstration's video as
  ``video_tokens`` ordered chunk embeddings (``video_tokens``).  It is trained with
  ``loss:unsup`` only: positive ``z_l = theta_l(Phi_L(l), s)`` of the episode's own
  instruction, negatives ``z != z_l`` in ``z_L = theta_l(Phi_L(L), s)`` (same states, every
  other instruction of L; candidates whose code equals the positive's are not negatives),
  ``onis.nn.info_nce`` with the positive left out of the denominator.  ``z_L`` is computed
  under ``torch.no_grad``: **no gradient of loss:unsup reaches theta_l** (paper App. B).
* Skill of step t: language ``z_t = theta_l(Phi_L(l), s_{t-H:t})``; video
  ``argmax_{z in z_L} sim(z, theta_v(Phi_V(v), s_{t-H:t}))``.  Both give a code index in
  [0, K).  ``L`` during training: the distinct episode-level instructions of the train
  data; at inference: the episode-level instructions of all 24 tasks of the scene
  (the instruction set of the environment; texts only, no data of the eval tasks).
* States are standardised with the train data's mean / std (stored with the model).
"""

from __future__ import annotations

import logging
import time
from typing import NamedTuple

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from onis.data.instructions import split_clauses
from onis.data.prefixes import episode_views, instruction_prefix
from onis.nn import MLP, VectorQuantizer, info_nce
from onis.params import HOLDS, LANGUAGE_CONTEXTS
from onis.clip import load_backbone
from onis.clip.backbone import backbone_name
from onis.clip.embed import Embeddings, video_tokens
from onis.skills.windows import state_windows
from onis.stage_io import Inputs, emb_key
from onis.utils.seeding import setup_torch
from onis.train import fit, log_curves, save_checkpoint
from onis.utils.device import current as current_device, generator as torch_generator

log = logging.getLogger(__name__)


class CausalTransformer(nn.Module):
    """Tokens [ctx_1..ctx_C, s_1..s_H] -> causal transformer -> the last token's output."""

    def __init__(self, ctx_dim: int, state_dim: int, n_ctx: int, H: int, d_model: int, n_heads: int,
                 n_layers: int, out_dim: int):
        super().__init__()
        self.ctx_proj = nn.Linear(ctx_dim, d_model)
        self.state_proj = nn.Linear(state_dim, d_model)
        self.pos = nn.Parameter(torch.randn(n_ctx + H, d_model) * 0.02)
        layer = nn.TransformerEncoderLayer(d_model, n_heads, 4 * d_model, dropout=0.0, batch_first=True,
                                           norm_first=True)
        self.enc = nn.TransformerEncoder(layer, n_layers, enable_nested_tensor=False)
        self.norm = nn.LayerNorm(d_model)
        self.head = nn.Linear(d_model, out_dim)
        self.register_buffer("mask", nn.Transformer.generate_square_subsequent_mask(n_ctx + H), persistent=False)

    def forward(self, ctx: torch.Tensor, states: torch.Tensor) -> torch.Tensor:
        """ctx (B, C, Dc), states (B, H, Ds); all-zero context tokens are padding (masked out as keys)."""
        x = torch.cat([self.ctx_proj(ctx), self.state_proj(states)], 1) + self.pos[None]
        pad = None
        valid = ctx.abs().sum(-1) > 0
        if not bool(valid.all()):
            keys = torch.cat([~valid, valid.new_zeros(states.shape[:2])], 1)
            pad = torch.zeros(keys.shape, dtype=x.dtype, device=x.device).masked_fill(keys, float("-inf"))
        h = self.enc(x, mask=self.mask, src_key_padding_mask=pad, is_causal=True)
        return self.head(self.norm(h[:, -1]))


class Losses(NamedTuple):
    total: torch.Tensor
    con: torch.Tensor
    bc: torch.Tensor
    vq: torch.Tensor
    codes: torch.Tensor       # (B,) code of the positive z_l


class UOnISModel(nn.Module):
    def __init__(self, text_dim: int, video_dim: int, state_dim: int, action_dim: int, H: int, n_video_tokens: int,
                 d_model: int = 64, n_heads: int = 4, n_layers: int = 1, codebook_size: int = 20,
                 codebook_dim: int = 10, bc_hidden: int = 128, bc_layers: int = 3, vq_beta: float = 0.25,
                 language_context: str = "sentence", n_text_tokens: int = 1, hold: str = "step"):
        super().__init__()
        if language_context not in LANGUAGE_CONTEXTS:
            raise ValueError(f"language_context must be one of {list(LANGUAGE_CONTEXTS)} (got {language_context!r})")
        if language_context == "sentence" and n_text_tokens != 1:
            raise ValueError("language_context sentence has one text token")
        self.H, self.n_video_tokens = H, n_video_tokens
        self.language_context, self.n_text_tokens = language_context, int(n_text_tokens)
        if hold not in HOLDS:
            raise ValueError(f"hold must be one of {list(HOLDS)} (got {hold!r})")
        self.hold = hold   # how long a code holds (code_anchors)
        self.theta_v = CausalTransformer(video_dim, state_dim, n_video_tokens, H, d_model, n_heads, n_layers,
                                         codebook_dim)
        self.theta_l = CausalTransformer(text_dim, state_dim, self.n_text_tokens, H, d_model, n_heads, n_layers,
                                         codebook_dim)
        self.vq = VectorQuantizer(codebook_size, codebook_dim, beta=vq_beta)
        self.f = MLP(state_dim + codebook_dim, action_dim, hidden=bc_hidden, n_layers=bc_layers)
        self.register_buffer("state_mean", torch.zeros(state_dim))
        self.register_buffer("state_std", torch.ones(state_dim))

    def norm_states(self, s: torch.Tensor) -> torch.Tensor:
        return (s - self.state_mean) / self.state_std

    def context(self, instruction: str, embed) -> np.ndarray:
        """Phi_L(l) as theta_l's context tokens (n_text_tokens, Dt): ``sentence``, the one embedding
        of the whole instruction (the paper); ``clauses``, its clauses' embeddings in order (split by
        separators only, :func:`onis.data.instructions.split_clauses`), padded with zero tokens.
        ``embed``: str -> (Dt,) (a :class:`onis.clip.text.TextEmbedder` or a dict lookup)."""
        return instruction_context(instruction, embed, self.language_context, self.n_text_tokens)

    # inputs below: states already normalised
    def z_l(self, text: torch.Tensor, S: torch.Tensor):
        """theta_l: context (B, C, Dt) (or one token (B, Dt)), S (B, H, Ds) -> VQOutput
        (straight-through z_q, loss, codes)."""
        return self.vq(self.theta_l(text[:, None] if text.dim() == 2 else text, S))

    def z_v(self, video: torch.Tensor, S: torch.Tensor) -> torch.Tensor:
        """theta_v: video tokens (B, n, Dv), S (B, H, Ds) -> (B, codebook_dim)."""
        return self.theta_v(video, S)

    @torch.no_grad()
    def candidates(self, texts: torch.Tensor, S: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """z_L = theta_l(Phi_L(L), S) for every instruction: codes (B, M), vectors (B, M, c).
        ``texts`` is (M, C, Dt) (the same set of contexts for every row) or (B, M, C, Dt) (a set per row)."""
        B = S.shape[0]
        if texts.dim() == 3:
            texts = texts[None].expand(B, -1, -1, -1)
        M = texts.shape[1]
        cont = self.theta_l(texts.reshape(B * M, *texts.shape[2:]),
                            S[:, None].expand(B, M, *S.shape[1:]).reshape(B * M, *S.shape[1:]))
        codes = self.vq.nearest(cont).reshape(B, M)
        return codes, self.vq.codebook(codes)

    def losses(self, texts: torch.Tensor, pos: torch.Tensor, video: torch.Tensor, S: torch.Tensor,
               s_t: torch.Tensor, a_t: torch.Tensor, alpha: float = 1.0, negatives: int = 0,
               gen: torch.Generator | None = None) -> Losses:
        """loss:unsup (theta_v only) + L_BC and the VQ term (theta_l, f, codebook).

        ``negatives = 0``: every other instruction of L is a candidate negative (the paper);
        ``k > 0``: k of them drawn per row (uniformly, without replacement; cheaper)."""
        texts = texts[:, None] if texts.dim() == 2 else texts   # (M, C, Dt)
        out = self.z_l(texts[pos], S)
        a_hat = self.f(torch.cat([s_t, out.z_q], 1))
        bc = (a_t - a_hat).norm(dim=1).mean()
        B, M = S.shape[0], texts.shape[0]
        rows = torch.arange(B)
        if 0 < negatives < M - 1:
            r = torch.rand(B, M, generator=gen)
            r[rows, pos] = 2.0
            neg = r.argsort(1)[:, :negatives]                      # (B, k), never the positive
            cand = torch.cat([pos[:, None], neg], 1)
        else:
            cand = torch.arange(M)[None].expand(B, M)
        # stop-gradient into theta_l: the candidates z_L are computed without a graph
        pos_col = (cand == pos[:, None]).float().argmax(1)
        other = cand.clone()
        codes, vecs = self.candidates(texts[other], S)
        codes[rows, pos_col] = out.indices                          # the positive: z_l itself (detached)
        vecs = vecs.clone()
        vecs[rows, pos_col] = out.z_q.detach()
        zv = F.normalize(self.z_v(video, S), dim=-1)
        logits = (zv[:, None, :] * F.normalize(vecs, dim=-1)).sum(-1) / alpha
        valid = codes != codes[rows, pos_col][:, None]
        keep = valid.any(1)
        if bool(keep.any()):
            con = info_nce(logits[keep], pos_col[keep], exclude_positive=True, valid=valid[keep])
        else:
            con = zv.sum() * 0.0
        return Losses(con + bc + out.loss, con, bc, out.loss, out.indices)

    # ---------------------------------------------------------------- inference
    @torch.no_grad()
    def encode_language(self, text: torch.Tensor, states: torch.Tensor, chunk: int = 4096,
                        anchors: np.ndarray | None = None) -> torch.Tensor:
        """Codes (T,) of an episode: its instruction's context (C, Dt) (or one token (Dt,)), raw states
        (T, Ds); step t carries the code of the window ending at ``anchors[t]`` (default: :meth:`anchors`)."""
        W, at = self._code_windows(states, anchors)
        text = torch.as_tensor(text)
        text = text[None] if text.dim() == 1 else text
        return torch.cat([self.z_l(text[None].expand(len(w), -1, -1), w).indices for w in W.split(chunk)])[at]

    @torch.no_grad()
    def encode_video(self, video: torch.Tensor, states: torch.Tensor, texts: torch.Tensor,
                     chunk: int = 1024, anchors: np.ndarray | None = None) -> torch.Tensor:
        """Codes (T,): argmax over z_L = theta_l(Phi_L(L), s) of sim(z, theta_v(Phi_V(v), s));
        ``texts``: the contexts of L, (M, C, Dt)."""
        W, at = self._code_windows(states, anchors)
        texts = texts[:, None] if texts.dim() == 2 else texts
        out = []
        for w in W.split(chunk):
            codes, vecs = self.candidates(texts, w)
            zv = F.normalize(self.z_v(video[None].expand(len(w), -1, -1), w), dim=-1)
            best = (zv[:, None] * F.normalize(vecs, dim=-1)).sum(-1).argmax(1)
            out.append(codes[torch.arange(len(w)), best])
        return torch.cat(out)[at]

    def anchors(self, T: int, boundaries=None) -> np.ndarray:
        """:func:`code_anchors` of a T-step episode for this model's ``hold``."""
        return code_anchors(T, self.hold, self.H, boundaries)

    def _code_windows(self, states: torch.Tensor, anchors=None):
        """The windows codes are inferred from (those ending at the anchor steps) and, per step, the
        index of its code among them."""
        W = _windows(self.norm_states(states), self.H)
        a = self.anchors(len(W)) if anchors is None else np.asarray(anchors)
        uniq, at = np.unique(a, return_inverse=True)
        return W[torch.as_tensor(uniq)], torch.as_tensor(at.reshape(-1))


def code_anchors(T: int, hold: str, H: int, boundaries=None) -> np.ndarray:
    """The step a(t) <= t whose window s_{a-H+1..a} gives step t its code (``skills.u_onis.hold``):
    ``step``, a(t) = t (the paper: a code per step); ``horizon``, every H-th step from the episode
    start (LISA's options, held H steps); ``reward``, the first step after the last per-subtask reward
    (``boundaries``, the steps whose actions completed a subtask): one code per rewarded segment (ours)."""
    t = np.arange(T)
    if hold == "step":
        return t
    if hold == "horizon":
        return (t // H) * H
    if hold == "reward":
        if boundaries is None:
            raise ValueError("hold: reward needs the episode's skill_boundaries")
        starts = np.concatenate([[0], np.asarray(boundaries, np.int64) + 1])
        starts = starts[starts < T]
        return starts[np.searchsorted(starts, t, side="right") - 1]
    raise ValueError(f"hold must be one of {list(HOLDS)} (got {hold!r})")


def instruction_context(instruction: str, embed, mode: str, n_tokens: int) -> np.ndarray:
    """See :meth:`UOnISModel.context`."""
    parts = [instruction] if mode == "sentence" else split_clauses(instruction)
    if len(parts) > n_tokens:
        raise ValueError(f"instruction {instruction!r} has {len(parts)} clauses; this U-OnIS reads at most {n_tokens}")
    toks = np.stack([np.asarray(embed(p), np.float32) for p in parts])
    out = np.zeros((n_tokens, toks.shape[1]), np.float32)
    out[:len(parts)] = toks
    return out


def _windows(states: torch.Tensor, H: int) -> torch.Tensor:
    return torch.as_tensor(state_windows(states.cpu().numpy(), H))


def architecture(p, text_dim, video_dim, state_dim, action_dim, n_text_tokens: int = 1) -> dict:
    """The model's constructor arguments from its params section (stored in the checkpoint)."""
    return dict(text_dim=int(text_dim), video_dim=int(video_dim), state_dim=int(state_dim), action_dim=int(action_dim),
                H=int(p.subtraj_len), n_video_tokens=int(p.video_tokens), d_model=int(p.d_model),
                n_heads=int(p.n_heads), n_layers=int(p.n_layers), codebook_size=int(p.codebook_size),
                codebook_dim=int(p.codebook_dim), bc_hidden=int(p.bc_hidden), bc_layers=int(p.bc_layers),
                vq_beta=float(p.vq_beta), language_context=language_context(p), n_text_tokens=int(n_text_tokens),
                hold=p.hold or "step")


def language_context(p) -> str:
    return p.language_context or "sentence"


class TrainData:
    """All train steps: padded state windows, actions, video tokens, instruction ids."""

    def __init__(self, episodes: list[dict], H: int):
        # episode dict: states (T, S), actions (T, A), video (n, D), instr (int), optional anchor (T,)
        # (the step whose window gives step t its code: code_anchors; absent: t itself)
        self.H = H
        blocks, starts, rows, ep_of, acts = [], [], [], [], []
        lags = []
        off = 0
        for e, ep in enumerate(episodes):
            s = ep["states"].astype(np.float32)
            T = len(s)
            blocks.append(np.concatenate([np.repeat(s[:1], H - 1, 0), s], 0))
            starts.append(off + np.arange(T))
            lags.append(np.arange(T) - np.asarray(ep.get("anchor", np.arange(T))))   # steps since t's anchor
            rows.append(off + H - 1 + np.arange(T))
            ep_of.append(np.full(T, e))
            acts.append(ep["actions"].astype(np.float32))
            off += T + H - 1
        self.big = torch.as_tensor(np.concatenate(blocks))
        self.start = torch.as_tensor(np.concatenate(starts))
        self.row = torch.as_tensor(np.concatenate(rows))
        self.ep = torch.as_tensor(np.concatenate(ep_of))
        self.lag = torch.as_tensor(np.concatenate(lags))
        self.actions = torch.as_tensor(np.concatenate(acts))
        self.video = torch.as_tensor(np.stack([ep["video"] for ep in episodes]).astype(np.float32))
        self.instr = torch.tensor([int(ep["instr"]) for ep in episodes])
        st = np.concatenate([ep["states"] for ep in episodes]).astype(np.float64)
        self.mean = torch.as_tensor(st.mean(0).astype(np.float32))
        std = st.std(0)
        self.std = torch.as_tensor(np.where(std < 1e-6, 1.0, std).astype(np.float32))

    def __len__(self):
        return int(self.row.shape[0])

    def batch(self, idx: torch.Tensor, model: UOnISModel):
        S = model.norm_states(self.big[(self.start[idx] - self.lag[idx])[:, None] + torch.arange(self.H)[None]])
        s_t = model.norm_states(self.big[self.row[idx]])
        e = self.ep[idx]
        return self.video[e], S, s_t, self.actions[idx], self.instr[e]


def train(model: UOnISModel, data: TrainData, texts: torch.Tensor, batch: int, steps: int, lr: float, alpha: float,
          seed: int, desc: str = "U-OnIS", negatives: int = 0):
    model.state_mean.copy_(data.mean)
    model.state_std.copy_(data.std)
    gen = torch_generator(seed)
    n = len(data)

    def step(i):
        idx = torch.randint(0, n, (min(batch, n),), generator=gen)
        video, S, s_t, a_t, pos = data.batch(idx, model)
        out = model.losses(texts, pos, video, S, s_t, a_t, alpha, negatives=negatives, gen=gen)
        used = int(torch.unique(out.codes).numel())
        return out.total, {"con": float(out.con.detach()), "bc": float(out.bc.detach()), "vq": float(out.vq.detach()), "codes_used": float(used)}

    return fit([(model.parameters(), lr)], step, steps, desc)


def load(path: str):
    ck = torch.load(path, map_location=current_device(), weights_only=False)
    if ck.get("kind") != "u_onis":
        raise ValueError(f"{path}: not a U-OnIS checkpoint")
    a = ck["arch"]
    model = UOnISModel(**a)
    model.load_state_dict(ck["state_dict"])
    model.eval()
    return model, ck


def instruction_texts(ck: dict) -> dict:
    """{text: Phi_L(text)} stored in a checkpoint -- every phrase its contexts are made of (the
    instructions, or their clauses) -- so that the language path needs no CLIP backbone for them."""
    if "phrases" in ck:
        return {s: ck["phrase_texts"][i] for i, s in enumerate(ck["phrases"])}
    known = {s: ck["texts"][i] for i, s in enumerate(ck["instructions"])}
    known.update({s: ck["train_texts"][i] for i, s in enumerate(ck["train_instructions"])})
    return known


def contexts(model: UOnISModel, ck: dict, instructions) -> torch.Tensor:
    """theta_l's contexts (M, C, Dt) of instructions whose phrases the checkpoint stores."""
    known = instruction_texts(ck)

    def lookup(text):
        if text not in known:
            raise ValueError(f"{text!r} has no stored text embedding in this U-OnIS checkpoint")
        return known[text]

    return torch.as_tensor(np.stack([model.context(s, lookup) for s in instructions]))


def run_stage(cfg, inputs: "Inputs", out: str, threads: int, rec) -> dict:
    """The ``train_u_onis`` stage: train episodes of every config, episode-level
    instructions only (never subtask labels; with ``prefixes`` the cut points come from the
    per-subtask reward, ``skill_boundaries``)."""
    from onis.data.index import DatasetIndex
    from onis.data.instructions import episode_instruction
    from onis.constants import task_set
    from onis.utils.seeding import derive_seed

    t_start = time.time()
    p = cfg.skills.u_onis
    seed = derive_seed(cfg.skills.seed, "train_u_onis")
    setup_torch(threads, seed)
    bb = load_backbone(inputs.backbone or {"name": "random"})
    idx = DatasetIndex(inputs.index)
    embs: dict[str, Embeddings] = {}
    prefixes, hold = bool(p.prefixes), p.hold or "step"
    eps, instr_list = [], []
    for ep in idx:  # TRAIN episodes only
        key = emb_key(ep.kind, ep.config_id)
        if key not in embs:
            if key not in inputs.emb:
                raise ValueError(f"no embedding file for {key} among the inputs")
            embs[key] = Embeddings(inputs.emb[key])
        d = ep.load(["states", "actions"] + (["skill_boundaries"] if prefixes or hold == "reward" else []))
        fe, fi = embs[key].frames(ep.key)
        for k, end in episode_views(len(d["states"]), d.get("skill_boundaries", ()), len(ep.subtasks), prefixes):
            instr = ep.instruction if k == len(ep.subtasks) else instruction_prefix(ep.instruction, k)
            if instr not in instr_list:
                instr_list.append(instr)
            frames = fe[np.asarray(fi) < end]
            eps.append({"states": d["states"][:end], "actions": d["actions"][:end],
                        "video": video_tokens(frames, int(p.video_tokens)), "instr": instr_list.index(instr),
                        "anchor": code_anchors(end, hold, int(p.subtraj_len), d.get("skill_boundaries"))})
    for e in embs.values():
        e.close()
    order = sorted(range(len(instr_list)), key=lambda i: instr_list[i])
    remap = {old: new for new, old in enumerate(order)}
    instr_list = [instr_list[i] for i in order]
    for e in eps:
        e["instr"] = remap[e["instr"]]
    H = int(p.subtraj_len)
    data = TrainData(eps, H)
    mode = language_context(p)
    tasks = list(task_set(cfg).tasks.values())
    all_instr = [episode_instruction(t) for t in tasks]
    n_text = 1 if mode == "sentence" else max(len(t) for t in tasks)
    phrases = sorted({x for s in instr_list + all_instr for x in ([s] if mode == "sentence" else split_clauses(s))})
    with torch.no_grad():
        phrase_texts = bb.encode_text(phrases).float()
    known = {s: phrase_texts[i].numpy() for i, s in enumerate(phrases)}
    texts = torch.as_tensor(np.stack([instruction_context(s, known.__getitem__, mode, n_text) for s in instr_list]))
    video_dim = int(data.video.shape[-1])
    torch.manual_seed(seed)
    arch = architecture(p, int(phrase_texts.shape[1]), video_dim, int(data.big.shape[1]), int(data.actions.shape[1]),
                        n_text)
    model = UOnISModel(**arch)
    log.info("U-OnIS: %d episode views (%d episodes), %d steps, %d train instructions, context %s, backbone %s",
             len(eps), len(idx), len(data), len(instr_list), mode, backbone_name(bb))
    curves = train(model, data, texts, int(p.batch_size), int(p.steps), float(p.lr), float(p.contrastive_alpha), seed,
                   negatives=int(p.negatives))
    model.eval()
    # code usage over a fixed sample of train steps (language path)
    g = torch_generator(seed + 1)
    sample = torch.randint(0, len(data), (min(4096, len(data)),), generator=g)
    with torch.no_grad():
        _, S, _, _, pos = data.batch(sample, model)
        used = torch.unique(model.z_l(texts[pos], S).indices).numel()
    ck = {"kind": "u_onis", "arch": arch, "state_dict": model.state_dict(), "train_instructions": instr_list,
          "instructions": all_instr, "phrases": phrases, "phrase_texts": phrase_texts,
          "backbone": backbone_name(bb), "seed": seed, "params": cfg.get("skills.u_onis"),
          "curves": curves, "codes_used": int(used)}
    save_checkpoint(out, ck)
    log_curves(rec, "u_onis", curves)
    rec.set_tag("backbone", backbone_name(bb))
    stats = {"episodes": len(idx), "views": len(eps), "steps_data": len(data), "codes_used": int(used), "seed": seed,
             "seconds": time.time() - t_start, "loss_first": curves["loss"][0], "loss_last": curves["loss"][-1]}
    log.info("U-OnIS: %d of %d codes used on train data -> %s", used, arch["codebook_size"], out)
    return stats
