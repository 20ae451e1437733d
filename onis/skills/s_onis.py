"""S-OnIS: the semantic skill sequence encoder with a learned language prompt.

Paper Sec. 3.2, ``eqn:semantic_skill_encoder_forward``, ``loss:prompt``, ``loss:sup``:

* ``z_L = Phi_L(L; theta_p)``: the CoOp-prompted text embeddings of the instruction set
  ``L`` = the subtask-level instructions of the scene's subtasks (``env.subtasks``).
* video: ``Phi_enc(v_{t:t+H}) = argmax_{z in z_L} sim(z, Phi_V(v_{t:t+H}))`` per step
  (sim is monotone in the cosine, so the argmax of the cosine).
* language: the instruction is split into clauses by separators only
  (:func:`onis.data.instructions.split_clauses`); each clause ``l_k`` is embedded by the
  backbone's text tower with the learned prompt, ``Phi_L(l_k; theta_p)``, and translated to
  the learned skill most similar to it: ``argmax_{z in z_L} cos(z, Phi_L(l_k; theta_p))``
  (:meth:`SOnIS.encode_language`).  No subtask name is looked up anywhere on this path, so a
  reworded instruction can map to a wrong skill (the instruction-variation table measures it).
* the skill *sequence* of a video: ``skills.s_onis.sequence`` = ``segment`` (default;
  each subtask one contiguous run, :mod:`onis.skills.sequence`), ``sticky`` or ``argmax``.
* ``theta_p`` (``prompt_tokens`` context vectors at the text width) is trained with
  ``loss:prompt``: ``-log(sim(Phi_V(v), Phi_L(l_t)) / sum_{l != l_t in L} sim(Phi_V(v), Phi_L(l)))``,
  ``onis.nn.info_nce`` with the positive left out of the denominator, temperature alpha,
  on the pairs ``(Phi_V(v_{t:t+H}), l_t)`` of the ANNOTATED subset only (the one place that
  reads ``subtask_instructions``).  ``label_at: start`` pairs the window with ``l_t`` as the
  paper writes it; ``middle`` with the instruction at the window's middle step.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
import torch

from onis.data.instructions import split_clauses, subtask_instruction
from onis.nn import cosine_logits, info_nce
from onis.clip import load_backbone
from onis.clip.backbone import backbone_name
from onis.clip.embed import Embeddings, clip_window_embeddings
from onis.skills.windows import described_step, skill_names
from onis.stage_io import Inputs
from onis.utils.seeding import setup_torch
from onis.train import fit, log_curves, save_checkpoint
from onis.utils.device import current as current_device, generator as torch_generator

log = logging.getLogger(__name__)


@dataclass
class SOnIS:
    """The trained encoder: the prompted skill embeddings ``z_L`` (n_skills, D)."""

    z_L: np.ndarray
    skill_names: list
    instructions: list
    H: int
    backbone: str = "?"
    train_accuracy: float | None = None
    probe_accuracy: float | None = None
    theta_p: "torch.Tensor | None" = None   # the learned context (n_ctx, text width)
    # a fine-tuned prompt's embeddings (onis.skills.finetune): they recognise the skills
    # (``scores``); z_L stays what pi_tr was trained with.  None: z_L recognises them too.
    z_match: np.ndarray | None = None

    @property
    def finetuned(self) -> bool:
        return self.z_match is not None

    # -- Phi_enc
    def scores(self, phi: np.ndarray) -> np.ndarray:
        """sim(z, Phi_V(v_{t:t+H})) for every step and skill: cosines (T, n_skills) (z: ``z_match``
        where the prompt was fine-tuned, else ``z_L``)."""
        z = self.z_L if self.z_match is None else self.z_match
        zl = z / np.linalg.norm(z, axis=1, keepdims=True)
        ph = phi / np.maximum(np.linalg.norm(phi, axis=1, keepdims=True), 1e-8)
        return ph @ zl.T

    def encode_video(self, phi: np.ndarray, method: str = "argmax", penalty: float = 0.0) -> np.ndarray:
        """Skill index per step from Phi_V(v_{t:t+H}) (T, D): the per-step argmax, or the
        sequence decoded by :func:`onis.skills.sequence.decode` (``skills.s_onis.sequence``)."""
        from onis.skills.sequence import decode

        return decode(self.scores(phi), method, penalty)

    def encode_video_in_order(self, phi: np.ndarray, order: list[int], penalty: float = 0.0) -> np.ndarray:
        """Skill index per step of a demonstration whose skills' ORDER is known (``order``: indices into
        z_L): only where each begins is decoded from the video (:func:`onis.skills.sequence.ordered`)."""
        from onis.skills.sequence import ordered

        order = np.asarray(order, np.int64)
        return order[ordered(self.scores(phi)[:, order], penalty)]

    def encode_video_rewarded(self, phi: np.ndarray, boundaries, order: list[int] | None = None) -> np.ndarray:
        """Skill index per step of a train episode cut by the environment's per-subtask reward
        (``boundaries``: the steps whose action completed a subtask; ours): each reward segment gets
        one skill, ``order``'s k-th for the k-th segment where the order is known (the instruction's),
        else the distinct skills that Phi_enc's mean scores over the segments favour
        (:func:`onis.skills.sequence.name_segments`)."""
        from onis.skills.sequence import name_segments, reward_segments

        seg = reward_segments(len(phi), boundaries)
        if order is not None:
            order = np.asarray(order, np.int64)
            return order[np.minimum(seg, len(order) - 1)]
        score = self.scores(phi)
        seg = np.minimum(seg, score.shape[1] - 1)   # steps after the last subtask's reward: its segment
        return name_segments(score, seg)[seg]

    def prompt_learner(self, backbone):
        """``Phi_L(.; theta_p)`` on ``backbone``'s text tower with the learned context."""
        from onis.clip.prompt import PromptLearner

        if self.theta_p is None:
            raise ValueError("this S-OnIS checkpoint has no theta_p")
        return PromptLearner(backbone, self.instructions, init=self.theta_p).eval()

    def text_encoder(self, backbone):
        """A function clauses -> prompted text embeddings (N, D) float32, cached per clause."""
        pl = self.prompt_learner(backbone)
        cache: dict[str, np.ndarray] = {}

        def enc(clauses):
            new = [c for c in dict.fromkeys(clauses) if c not in cache]
            if new:
                with torch.no_grad():
                    z = pl.encode_with_prompt(new).float().cpu().numpy()
                cache.update(zip(new, z))
            return np.stack([cache[c] for c in clauses])

        return enc

    def language_scores(self, instruction: str, text_encoder) -> tuple[list[str], np.ndarray]:
        """The clauses of ``instruction`` and their cosines to every learned skill (n_clauses, n_skills)."""
        clauses = split_clauses(instruction)
        return clauses, self.scores(np.asarray(text_encoder(clauses), np.float32))

    def encode_language(self, instruction: str, text_encoder) -> list[int]:
        """The skill sequence of an instruction: per clause, the most similar learned skill."""
        _, sim = self.language_scores(instruction, text_encoder)
        return [int(i) for i in sim.argmax(1)]

    def embedding(self, idx) -> np.ndarray:
        return self.z_L[np.asarray(idx, np.int64)]

    @property
    def dim(self) -> int:
        return int(self.z_L.shape[1])

    @classmethod
    def load(cls, path: str) -> "SOnIS":
        return cls.from_checkpoint(torch.load(path, map_location=current_device(), weights_only=False), path)

    @classmethod
    def from_checkpoint(cls, ck: dict, path: str = "checkpoint") -> "SOnIS":
        if ck.get("kind") != "s_onis":
            raise ValueError(f"{path}: not an S-OnIS checkpoint")
        return cls(z_L=ck["z_L"].cpu().numpy().astype(np.float32), skill_names=list(ck["skill_names"]),
                   instructions=list(ck["instructions"]), H=int(ck["H"]), backbone=ck.get("backbone", "?"),
                   train_accuracy=ck.get("train_accuracy"), probe_accuracy=ck.get("probe_accuracy"),
                   theta_p=(ck.get("theta_p") or {}).get("ctx"),
                   z_match=None if ck.get("z_match") is None else ck["z_match"].cpu().numpy().astype(np.float32))


def annotated_episodes(index, n: int | None = None) -> list:
    """The first ``n`` annotated episodes in the file's order (demo_0, demo_1, ...; ``None``: all)."""
    eps = list(index.episodes(kind="annotated"))
    if n is not None and n > len(eps):
        raise ValueError(f"skills.s_onis.annotations = {n}: the data has only {len(eps)} annotated episodes "
                         "(data.annotated_episodes)")
    return eps if n is None else eps[:n]


def annotated_pairs(index, emb: "Embeddings", skill_names: list, H: int, label_at: str = "start",
                    n_episodes: int | None = None):
    """(Phi_V(v_{t:t+H}) (N, D) float32, skill index of l_t (N,)) over the first ``n_episodes``
    annotated episodes (None: all)."""
    # the annotation's subtask-level instruction IS the label: canonical phrase -> its skill
    label_of = {subtask_instruction(n): i for i, n in enumerate(skill_names)}
    X, Y = [], []
    for ep in annotated_episodes(index, n_episodes):
        d = ep.load(["subtask_instructions"])
        fe, fi = emb.frames(ep.key)
        T = ep.length
        X.append(clip_window_embeddings(fe, fi, T, H))
        unknown = sorted({s for s in d["subtask_instructions"] if s not in label_of})
        if unknown:
            raise ValueError(f"annotated episode {ep.key}: subtask instructions {unknown} are not among L = "
                             f"{sorted(label_of)}")
        lab = np.asarray([label_of[s] for s in d["subtask_instructions"]], np.int64)
        Y.append(lab[described_step(T, H, label_at)])
    if not X:
        raise ValueError("no annotated episodes in the index")
    return np.concatenate(X), np.concatenate(Y)


def train(cfg, backbone, X: np.ndarray, Y: np.ndarray, seed: int, desc: str = "S-OnIS prompt"):
    """Learn theta_p on the pairs (X, Y); returns (prompt learner, curves)."""
    from onis.clip.prompt import PromptLearner

    p = cfg.skills.s_onis
    names = skill_names(cfg)
    L = [subtask_instruction(n) for n in names]
    torch.manual_seed(seed)
    pl = PromptLearner(backbone, L, n_ctx=int(p.prompt_tokens))
    return pl, _fit_prompt(pl, X, Y, batch=int(p.batch_size), steps=int(p.steps), lr=float(p.lr),
                           alpha=float(p.contrastive_alpha), seed=seed, desc=desc)


def _fit_prompt(pl, X, Y, batch, steps, lr, alpha, seed, desc):
    Xt, Yt = torch.as_tensor(np.ascontiguousarray(X, np.float32)), torch.as_tensor(Y)
    gen = torch_generator(seed)
    n = Xt.shape[0]

    def step(i):
        b = torch.randint(0, n, (min(batch, n),), generator=gen) if batch < n else torch.arange(n)
        zL = pl()
        logits = cosine_logits(Xt[b], zL, alpha)
        loss = info_nce(logits, Yt[b], exclude_positive=True)
        acc = (logits.argmax(1) == Yt[b]).float().mean()
        return loss, {"acc": float(acc)}

    return fit([(pl.parameters(), lr)], step, steps, desc)


def linear_probe_accuracy(X: np.ndarray, Y: np.ndarray, seed: int, steps: int = 300) -> float:
    """Diagnostic of the backbone, not of S-OnIS: training accuracy of a softmax regression on
    the centred window embeddings (how well Phi_V separates the subtasks at all)."""
    g = torch_generator(seed)
    Xc = torch.as_tensor(X - X.mean(0))
    Xc = Xc / Xc.norm(dim=1, keepdim=True).clamp_min(1e-8)
    Yt = torch.as_tensor(Y)
    W = (torch.randn(X.shape[1], int(Y.max()) + 1, generator=g) * 0.01).requires_grad_()
    opt = torch.optim.Adam([W], 1e-2)
    for _ in range(steps):
        loss = torch.nn.functional.cross_entropy(Xc @ W * 10, Yt)
        opt.zero_grad()
        loss.backward()
        opt.step()
    return float(((Xc @ W).argmax(1) == Yt).float().mean())


def run_stage(cfg, inputs: "Inputs", out: str, threads: int, rec) -> dict:
    """The ``train_s_onis`` stage."""
    import time

    from onis.data.index import DatasetIndex
    from onis.utils.seeding import derive_seed

    t_start = time.time()
    p = cfg.skills.s_onis
    seed = derive_seed(cfg.skills.seed, "train_s_onis")
    setup_torch(threads, seed)
    bb = load_backbone(inputs.backbone or {"name": "random"})
    names = skill_names(cfg)
    H = int(p.clip_frames)
    idx = DatasetIndex(inputs.index)
    emb = Embeddings(inputs.emb["annotated"])
    n_eps = len(annotated_episodes(idx, p.annotations))
    X, Y = annotated_pairs(idx, emb, names, H, str(p.label_at), p.annotations)
    emb.close()
    log.info("S-OnIS: %d annotated pairs from %d annotated episodes (window H=%d), skills %s, backbone %s", len(Y),
             n_eps, H, names, backbone_name(bb))
    pl, curves = train(cfg, bb, X, Y, seed)
    with torch.no_grad():
        zL = pl().detach().float()
    enc = SOnIS(z_L=zL.cpu().numpy(), skill_names=names, instructions=[subtask_instruction(n) for n in names], H=H)
    pred = enc.encode_video(X)
    train_acc = float((pred == Y).mean())
    probe = linear_probe_accuracy(X, Y, seed)
    theta_p = {k: v.detach().clone() for k, v in pl.named_parameters() if v.requires_grad}
    ck = {
        "kind": "s_onis", "theta_p": theta_p, "z_L": zL, "skill_names": names,
        "instructions": enc.instructions, "H": H, "n_ctx": int(p.prompt_tokens),
        "backbone": backbone_name(bb), "embed_dim": int(zL.shape[1]), "seed": seed,
        "n_pairs": int(len(Y)), "annotated_episodes": n_eps, "params": cfg.get("skills.s_onis"), "curves": curves,
        "train_accuracy": train_acc, "probe_accuracy": probe,
    }
    save_checkpoint(out, ck)
    log_curves(rec, "s_onis", curves)
    shapes = {k: list(v.shape) for k, v in theta_p.items()}
    stats = {"pairs": int(len(Y)), "annotated_episodes": n_eps, "train_accuracy": train_acc, "probe_accuracy": probe, "seed": seed, "seconds": time.time() - t_start,
             "loss_first": curves["loss"][0], "loss_last": curves["loss"][-1]}
    rec.set_tag("backbone", backbone_name(bb))
    rec.set_tag("theta_p_shapes", shapes)
    log.info("S-OnIS: theta_p %s, train accuracy %.3f (linear probe of the backbone %.3f) -> %s", shapes, train_acc,
             probe, out)
    return stats
