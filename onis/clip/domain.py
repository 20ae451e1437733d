"""The ``domain`` CLIP backbone: a small open_clip model pretrained inside the pipeline.

For machines without OpenAI's ViT-B-32 weights.  Honest by construction (docs/method.md, section 5):

* **Its own corpus** (stage ``domain_corpus``, :func:`generate_corpus`): single-subtask clips
  rolled out with the env and the expert under their own seeds
  (``derive_seed(data.seed, "domain_corpus", ...)``, kind code 3: never an episode of the
  OnIS datasets).  A clip is one subtask of the scene: the episode first runs a prefix of
  0..``max_prefix`` other subtasks (not rendered; it puts the scene in a varied state:
  doors open, drawers shut, ...) and then the target subtask.  The prefix is always the
  beginning of a TRAIN task (:func:`train_prefixes`): the episode is that train task, stopped
  when the clip's subtask is done, so no clip follows an eval-task order beyond the prefixes
  that train tasks share.  The target subtask's frames are
  rendered like the datasets' (same camera and ``data.render_size``; every
  ``clip.domain.frame_stride`` steps: rendering dominates the corpus' cost, and more clips
  with fewer frames each give more diversity).  Dynamics: b = 0 and m drawn from ``dynamics.train_m``.
  No subtask-level label of any OnIS dataset is read.
* **Captions from a grammar of its own** (:func:`captions`): verbs, synonyms, object nouns,
  particles, location modifiers and sentence templates.  The grammar never produces a
  training instruction verbatim (``"slide puck"``), never contains a held-out variant of
  the instruction-variation evaluation (``onis.data.instructions.heldout_phrases()``), and
  never uses, for a subtask, any word of that subtask's held-out variants that its
  canonical phrase lacks (``banned_words``: e.g. no "press" for the button, no "shut" for
  the drawer, no colour words at all) -- so held-out variants stay unseen.
* **Training** (stage ``train_domain_clip``, :func:`train_domain_clip`): contrastive
  image-text training of the whole model on (frame, caption) pairs, a caption drawn anew
  from the grammar for every frame and epoch.  Because a batch holds many frames of the
  same subtask, every caption of the frame's subtask in the batch counts as a positive
  (label-aware InfoNCE, as in UniCL) instead of one-hot CLIP targets.
* **Evaluation** on held-out clips (``heldout_fraction`` of the clips of each subtask,
  never trained on): zero-shot retrieval, frame -> the most similar of the canonical
  subtask instructions of ``onis.data.instructions`` (which the grammar never produced
  verbatim), per frame and per H-step window (Phi_V); also, for information, with the
  held-out verb-replacement variants as the texts.  ``results/clip/domain_metrics.json``.

A ``domain`` result is not an ``openai`` result: tables.md names the backbone.
"""
from __future__ import annotations

import functools
import itertools
import json
import logging
import math
import os
import re
import time
from typing import TYPE_CHECKING, Any, Sequence

import numpy as np

from onis.utils import timing
from onis.utils.device import generator as torch_generator
from onis.utils.progress import progress as progress_bar

if TYPE_CHECKING:  # pragma: no cover
    from onis import params

log = logging.getLogger(__name__)

# --------------------------------------------------------------------------- caption grammar
# (base, 3rd person, gerund, past participle, particle placed after the object)
_V = tuple
GRAMMAR: dict[str, dict[str, Any]] = {
    "slide puck": {
        "verbs": [("slide", "slides", "sliding", "slid", ""), ("push", "pushes", "pushing", "pushed", ""),
                  ("shove", "shoves", "shoving", "shoved", ""), ("nudge", "nudges", "nudging", "nudged", ""),
                  ("guide", "guides", "guiding", "guided", ""), ("sweep", "sweeps", "sweeping", "swept", "")],
        "nouns": ["puck", "hockey puck", "round puck", "flat puck", "disc"],
        "suffixes": ["", " into the net", " into its net", " across the table", " forward", " to the middle",
                     " over the table", " into the goal net"],
    },
    "close drawer": {
        "verbs": [("close", "closes", "closing", "closed", ""), ("push", "pushes", "pushing", "pushed", " in"),
                  ("slide", "slides", "sliding", "slid", " in"), ("push", "pushes", "pushing", "pushed", " closed"),
                  ("close", "closes", "closing", "closed", " up")],
        "nouns": ["drawer", "sliding drawer", "open drawer", "drawer on the right", "drawer under the button"],
        "suffixes": ["", " all the way", " completely", " until it stops", " with the gripper"],
    },
    "push button": {
        "verbs": [("push", "pushes", "pushing", "pushed", ""), ("hit", "hits", "hitting", "hit", ""),
                  ("tap", "taps", "tapping", "tapped", ""), ("push", "pushes", "pushing", "pushed", " down"),
                  ("click", "clicks", "clicking", "clicked", ""), ("poke", "pokes", "poking", "poked", "")],
        "nouns": ["button", "round button", "button on top", "top button", "button on the drawer"],
        "suffixes": ["", " once", " firmly", " from above", " with the gripper"],
    },
    "open door": {
        "verbs": [("open", "opens", "opening", "opened", ""), ("swing", "swings", "swinging", "swung", " open"),
                  ("push", "pushes", "pushing", "pushed", " open"), ("open", "opens", "opening", "opened", " up")],
        "nouns": ["door", "safe door", "door of the safe", "hinged door", "safe's door"],
        "suffixes": ["", " wide", " all the way", " to the left", " fully", " with the gripper"],
    },
    # alternative objects of the four slots (other scenes)
    "close box": {
        "verbs": [("close", "closes", "closing", "closed", ""), ("cover", "covers", "covering", "covered", "")],
        "nouns": ["box", "small box", "open box"],
        "suffixes": ["", " completely", " with the gripper"],
    },
    "press handle": {
        "verbs": [("press", "presses", "pressing", "pressed", ""), ("lower", "lowers", "lowering", "lowered", "")],
        "nouns": ["handle", "grip handle", "handle on the left"],
        "suffixes": ["", " all the way", " firmly"],
    },
    "pull lever": {
        "verbs": [("pull", "pulls", "pulling", "pulled", ""), ("yank", "yanks", "yanking", "yanked", "")],
        "nouns": ["lever", "small lever", "lever arm"],
        "suffixes": ["", " all the way", " towards the robot"],
    },
    "insert stick": {
        "verbs": [("insert", "inserts", "inserting", "inserted", ""), ("slot", "slots", "slotting", "slotted", " in")],
        "nouns": ["stick", "peg", "rod"],
        "suffixes": ["", " all the way", " carefully"],
    },
    # the long-horizon scene's own objects (onis.envs.long_horizon)
    "turn dial": {
        "verbs": [("turn", "turns", "turning", "turned", ""), ("rotate", "rotates", "rotating", "rotated", ""),
                  ("twist", "twists", "twisting", "twisted", "")],
        "nouns": ["dial", "round dial", "knob dial", "dial in front"],
        "suffixes": ["", " a quarter turn", " clockwise", " with the gripper"],
    },
    "open faucet": {
        "verbs": [("open", "opens", "opening", "opened", ""), ("turn", "turns", "turning", "turned", " on"),
                  ("swing", "swings", "swinging", "swung", " open")],
        "nouns": ["faucet", "tap", "faucet handle", "water faucet"],
        "suffixes": ["", " all the way", " to the side", " with the gripper"],
    },
    "press coffee button": {
        "verbs": [("press", "presses", "pressing", "pressed", ""), ("push", "pushes", "pushing", "pushed", " in")],
        "nouns": ["coffee button", "button of the coffee machine", "coffee machine button", "coffee maker's button"],
        "suffixes": ["", " once", " firmly", " to make coffee"],
    },
    "open window": {
        "verbs": [("open", "opens", "opening", "opened", ""), ("slide", "slides", "sliding", "slid", " open")],
        "nouns": ["window", "sliding window", "window at the back", "window pane"],
        "suffixes": ["", " all the way", " sideways", " with the gripper"],
    },
}
TEMPLATES = (
    "{V} the {N}{P}{S}",
    "{V} {N}{P}{S}",
    "the robot {V3} the {N}{P}{S}",
    "robot arm {Vg} the {N}{P}{S}",
    "{Vg} the {N}{P}{S}",
    "the gripper {V3} the {N}{P}{S}",
    "the {N} is {Vp}{P}{S}",
    "the {N} gets {Vp}{P}{S} by the robot",
)
FUNCTION_WORDS = frozenset({"the", "a", "an", "on", "to", "of", "in", "into"})
COLOURS = frozenset({"red", "black", "green", "blue", "brown", "yellow", "white", "grey", "gray", "orange",
                     "purple", "pink"})
_WORD = re.compile(r"[a-z0-9']+")


def words(text: str) -> list[str]:
    """The lower-cased words of ``text`` (the grammar's and the word-knowledge mapper's tokens)."""
    return _WORD.findall(text.lower())


def _content(text: str) -> list[str]:
    return [w for w in words(text) if w not in ("the", "a", "an")]


@functools.lru_cache(maxsize=None)
def banned_words(subtask: str) -> frozenset[str]:
    """Words the grammar may not use for ``subtask``: every word of its held-out variants
    that its canonical phrase lacks (function words aside), and all colour words."""
    from onis.data.instructions import REPHRASINGS, subtask_instruction

    canon = set(words(subtask_instruction(subtask)))
    out = set(COLOURS)
    for table in REPHRASINGS.values():
        if subtask in table:
            out |= {w for w in words(table[subtask]) if w not in canon and w not in FUNCTION_WORDS}
    return frozenset(out)


def _contains_seq(words: Sequence[str], sub: Sequence[str]) -> bool:
    n = len(sub)
    return n > 0 and any(tuple(words[i:i + n]) == tuple(sub) for i in range(len(words) - n + 1))


@functools.lru_cache(maxsize=None)
def _excluded() -> tuple[tuple[tuple[str, ...], ...], frozenset[str]]:
    from onis.data.instructions import heldout_phrases, training_instructions

    return (tuple(tuple(_content(h)) for h in heldout_phrases()),
            frozenset(" ".join(words(t)) for t in training_instructions()))


def caption_is_allowed(caption: str, subtask: str) -> bool:
    """No banned word, no held-out phrase (articles ignored), not a training instruction."""
    held, train = _excluded()
    ws = words(caption)
    if set(ws) & banned_words(subtask):
        return False
    cw = _content(caption)
    if any(_contains_seq(cw, h) for h in held):
        return False
    return " ".join(ws) not in train


@functools.lru_cache(maxsize=None)
def _captions(subtask: str) -> tuple[str, ...]:
    return tuple(_make_captions(subtask))


def captions(subtask: str) -> list[str]:
    """Every caption of the grammar for ``subtask`` (sorted, deduplicated, filtered)."""
    return list(_captions(subtask))


def _make_captions(subtask: str) -> list[str]:
    """Every caption of the grammar for ``subtask`` (sorted, deduplicated, filtered)."""
    if subtask not in GRAMMAR:
        raise KeyError(f"domain caption grammar has no entry for subtask {subtask!r} (known: {sorted(GRAMMAR)})")
    g = GRAMMAR[subtask]
    out = set()
    for (v, v3, vg, vp, p), n, s, t in itertools.product(g["verbs"], g["nouns"], g["suffixes"], TEMPLATES):
        c = t.format(V=v, V3=v3, Vg=vg, Vp=vp, N=n, P=p, S=s)
        c = " ".join(c.split())
        if caption_is_allowed(c, subtask):
            out.add(c)
    return sorted(out)


# --------------------------------------------------------------------------- corpus
def train_prefixes(cfg, max_prefix: int) -> dict[str, list[tuple[tuple[str, ...], int]]]:
    """Per subtask, the (prefix, train task id) pairs a corpus clip may follow: the prefix is
    the part of a TRAIN task (the scene's train ids, ``onis.data.generate.scene_task_ids``) before that subtask, at most
    ``max_prefix`` long; the task is the first train task (by id) with that prefix and subtask.
    So no clip follows an eval-task order beyond the prefixes that train tasks share."""
    import onis.envs as api
    from onis.data.generate import scene_task_ids, task_list

    tasks = task_list(cfg, api)
    out: dict[str, dict[tuple[str, ...], int]] = {}
    for tid in sorted(scene_task_ids(cfg, "train", api)):
        t = tasks[tid]
        for k, s in enumerate(t):
            if k <= max_prefix:
                out.setdefault(s, {}).setdefault(tuple(t[:k]), tid)
    return {s: sorted(d.items()) for s, d in out.items()}


def corpus_specs(cfg) -> list[dict]:
    """The clips to generate: target subtask, prefix (a train-task prefix), train task, seed, m,
    split (deterministic).  The prefix length is drawn uniformly among the lengths 0..max_prefix
    that train tasks offer for the subtask, then the prefix uniformly among those of that length."""
    from onis.data.generate import derive_seed

    subtasks = list(cfg.env.subtasks)
    d = cfg.clip.domain
    base = cfg.data.seed
    train_m = list(cfg.dynamics.train_m)
    n = d.clips_per_subtask
    n_held = max(1, int(math.ceil(d.heldout_fraction * n))) if n > 1 else 0
    allowed = train_prefixes(cfg, d.max_prefix)
    specs = []
    for si, s in enumerate(subtasks):
        held = set(np.random.default_rng(derive_seed(base, "domain_corpus", 0, si, -1))
                   .permutation(n)[:n_held].tolist())
        by_len: dict[int, list] = {}
        for prefix, tid in allowed.get(s, []):
            by_len.setdefault(len(prefix), []).append((prefix, tid))
        if not by_len:
            raise ValueError(f"clip.domain: no train task reaches subtask {s!r} within max_prefix "
                             f"= {d.max_prefix} other subtasks")
        lengths = sorted(by_len)
        for i in range(n):
            seed = derive_seed(base, "domain_corpus", -1, si, i)
            rng = np.random.default_rng(seed)
            k = lengths[int(rng.integers(len(lengths)))]
            prefix, tid = by_len[k][int(rng.integers(len(by_len[k])))]
            m = float(train_m[int(rng.integers(len(train_m)))])
            specs.append({"subtask": s, "subtask_index": si, "clip": i, "prefix": list(prefix), "task_id": tid,
                          "seed": seed, "m": m, "split": "heldout" if i in held else "train"})
    return specs


def _rollout_clip(env, expert_cls, seed: int, target_stage: int, stride: int, dynamics=None):
    """Roll out until the target stage ends; render the target stage every ``stride`` steps."""
    obs, info = env.reset(seed=int(seed), options={"dynamics": dynamics} if dynamics is not None else None)
    expert = expert_cls(env)
    frames, steps = [], []
    t = t_start = 0
    started = False
    while True:
        stage = int(info.get("n_completed", info.get("stage", 0)))
        if stage > target_stage:
            break
        if stage == target_stage:
            if not started:
                started, t_start = True, t
            if (t - t_start) % stride == 0:
                frames.append(np.ascontiguousarray(env.render()))
                steps.append(t - t_start)
        a = np.asarray(expert.act(obs, info), dtype=np.float32)
        obs, _, terminated, truncated, info = env.step(a)
        t += 1
        if terminated or truncated:
            break
    success = int(info.get("n_completed", 0)) > target_stage
    return frames, np.asarray(steps, np.int32), success, (t - t_start if started else 0)


def generate_corpus(cfg, out_path: str, progress: bool = True) -> dict:
    """Stage ``domain_corpus``: write the single-subtask clip corpus (HDF5, atomic)."""
    import h5py

    import onis.envs as api
    from onis.data.generate import make_env, task_list
    from onis.utils.io import atomic_path

    specs = corpus_specs(cfg)
    stride = cfg.clip.domain.frame_stride
    size = cfg.data.render_size
    t0 = time.time()
    tasks = task_list(cfg, api)
    seq = lambda sp: tuple(tasks[sp["task_id"]])  # noqa: E731  (the train task the clip's prefix belongs to)
    order = sorted(range(len(specs)), key=lambda j: (seq(specs[j]), j))
    results: dict[int, tuple] = {}
    bar = progress_bar(total=len(specs), desc="domain corpus", unit="clip", enabled=progress)
    env, key = None, None
    try:
        for j in order:
            sp = specs[j]
            k = seq(sp)  # the episode stops when the clip's subtask is done: the rest never runs
            dyn = api.DynamicsParams(m=sp["m"], b=0.0, l=sp["m"])
            if env is None or k != key:  # one env per subtask sequence; dynamics per episode
                if env is not None:
                    env.close()
                env = make_env(api, cfg, k, dyn, sp["seed"])
                key = k
            results[j] = _rollout_clip(env, api.Expert, sp["seed"], len(sp["prefix"]), stride, dyn)
            if bar is not None:
                bar.update(1)
    finally:
        if env is not None:
            env.close()
        if bar is not None:
            bar.close()
    n_frames = n_ok = 0
    with atomic_path(out_path) as tmp, h5py.File(tmp, "w", track_order=True) as f:
        f.attrs["kind"] = "domain_corpus"
        f.attrs["subtasks"] = json.dumps(list(cfg.env.subtasks))
        f.attrs["render_size"] = size
        f.attrs["frame_stride"] = stride
        f.attrs["n_clips"] = len(specs)
        f.attrs["params"] = json.dumps({"clip.domain": cfg.get("clip.domain"), "data.seed": cfg.get("data.seed"),
                                        "env": cfg.get("env")}, sort_keys=True)
        g = f.create_group("clips")
        for j, sp in enumerate(specs):
            frames, steps, ok, length = results[j]
            c = g.create_group(f"clip_{j:05d}")
            for a in ("subtask", "subtask_index", "task_id", "seed", "m", "split"):
                c.attrs[a] = sp[a]
            c.attrs["prefix"] = json.dumps(sp["prefix"])
            c.attrs["success"] = bool(ok)
            c.attrs["num_samples"] = int(length)
            fr = np.stack(frames) if frames else np.zeros((0, size, size, 3), np.uint8)
            c.create_dataset("frames", data=fr, compression="gzip", compression_opts=4,
                             chunks=(1, size, size, 3) if len(fr) else None, track_times=False)
            c.create_dataset("frame_index", data=steps, track_times=False)
            n_frames += len(fr)
            n_ok += bool(ok)
    dt = time.time() - t0
    return {"clips": len(specs), "frames": n_frames, "expert_success": n_ok / max(1, len(specs)),
            "heldout_clips": sum(s["split"] == "heldout" for s in specs), "seconds": dt}


def load_corpus(path: str) -> dict:
    """All clips in memory: frames (N, S, S, 3) uint8, label, clip id, step, split per frame."""
    import h5py

    frames, labels, clip_ids, steps, split = [], [], [], [], []
    clips = []
    with h5py.File(path, "r") as f:
        subtasks = json.loads(f.attrs["subtasks"])
        for j, k in enumerate(sorted(f["clips"].keys())):
            c = f["clips"][k]
            fr = c["frames"][()]
            if len(fr) == 0:
                continue
            frames.append(fr)
            n = len(fr)
            labels.append(np.full(n, int(c.attrs["subtask_index"]), np.int64))
            clip_ids.append(np.full(n, j, np.int64))
            steps.append(c["frame_index"][()])
            sp = str(c.attrs["split"])
            split.append(np.full(n, sp == "heldout", bool))
            clips.append({"id": j, "subtask_index": int(c.attrs["subtask_index"]), "split": sp,
                          "num_samples": int(c.attrs["num_samples"])})
    return {"subtasks": subtasks, "frames": np.concatenate(frames), "labels": np.concatenate(labels),
            "clip_ids": np.concatenate(clip_ids), "steps": np.concatenate(steps),
            "heldout": np.concatenate(split), "clips": clips}


# --------------------------------------------------------------------------- model
def domain_model_config(d: "params.DomainClip") -> dict:
    """open_clip model config of the domain backbone from ``clip.domain``.

    ``vision_arch: vit`` (default): ViT with ``vision_layers`` blocks of ``vision_width``,
    patches of ``patch_size``; ``resnet``: open_clip's ModifiedResNet (CLIP's RN50 design,
    attention pooling) with ``vision_layers`` bottlenecks per stage and stem width
    ``vision_width``."""
    if d.vision_arch == "resnet":
        vision = {"image_size": d.image_size, "layers": [d.vision_layers] * 4, "width": d.vision_width,
                  "head_width": 64}
    else:
        vision = {"image_size": d.image_size, "layers": d.vision_layers, "width": d.vision_width,
                  "patch_size": d.patch_size, "head_width": 64}
    return {
        "embed_dim": d.embed_dim,
        "vision_cfg": vision,
        "text_cfg": {"context_length": 77, "vocab_size": 49408, "width": d.text_width,
                     "heads": max(1, d.text_width // 64), "layers": d.text_layers},
    }


def label_aware_loss(img, txt, labels, logit_scale):
    """Symmetric InfoNCE where every same-label caption in the batch is a positive."""
    import torch

    logits = logit_scale * img @ txt.t()
    pos = (labels[:, None] == labels[None, :]).float()
    tgt = pos / pos.sum(1, keepdim=True)
    li = -(tgt * torch.log_softmax(logits, dim=1)).sum(1).mean()
    lt = -(tgt.t() * torch.log_softmax(logits.t(), dim=1)).sum(1).mean()
    return 0.5 * (li + lt)


def _augment(x, shift: int, gen):
    """Random translation by up to ``shift`` px (replicate padding) and brightness jitter."""
    import torch
    import torch.nn.functional as F

    n, _, h, w = x.shape
    if shift > 0:
        xp = F.pad(x, (shift, shift, shift, shift), mode="replicate")
        dx = torch.randint(0, 2 * shift + 1, (n,), generator=gen)
        dy = torch.randint(0, 2 * shift + 1, (n,), generator=gen)
        x = torch.stack([xp[i, :, dy[i]:dy[i] + h, dx[i]:dx[i] + w] for i in range(n)])
    scale = 1.0 + 0.1 * (torch.rand(n, 1, 1, 1, generator=gen) * 2 - 1)
    return (x * scale).clamp_(0, 1)


def _resized_uint8(frames: np.ndarray, size: int, batch: int = 512):
    """uint8 NHWC frames resized (bicubic, antialiased: as ``preprocess_frames``) to ``size``."""
    import torch
    import torch.nn.functional as F

    x = torch.as_tensor(np.ascontiguousarray(frames))
    if x.shape[1] == size:
        return x
    out = []
    for i in range(0, len(x), batch):
        b = x[i:i + batch].permute(0, 3, 1, 2).float()
        b = F.interpolate(b, size=(size, size), mode="bicubic", antialias=True, align_corners=False)
        out.append(b.clamp_(0, 255).round_().to(torch.uint8).permute(0, 2, 3, 1))
    return torch.cat(out)


def _encode_frames(model, frames: np.ndarray, size: int, batch: int = 512) -> np.ndarray:
    import torch
    import torch.nn.functional as F

    from onis.clip.backbone import preprocess_frames
    from open_clip.constants import OPENAI_DATASET_MEAN, OPENAI_DATASET_STD

    out = []
    model.eval()
    with torch.inference_mode():
        for i in range(0, len(frames), batch):
            x = preprocess_frames(frames[i:i + batch], size, OPENAI_DATASET_MEAN, OPENAI_DATASET_STD)
            out.append(F.normalize(model.encode_image(x), dim=-1).float().cpu().numpy())
    return np.concatenate(out) if out else np.zeros((0, model.text_projection.shape[1]), np.float32)


def evaluate_retrieval(model, tokenizer, corpus: dict, size: int, H: int, mask=None) -> dict:
    """Zero-shot subtask retrieval on the frames selected by ``mask`` (default: held-out)."""
    import torch

    from onis.clip.backbone import text_features
    from onis.clip.embed import clip_embeddings_all
    from onis.data.instructions import REPHRASINGS, subtask_instruction

    subtasks = corpus["subtasks"]
    mask = corpus["heldout"] if mask is None else mask
    idx = np.flatnonzero(mask)
    emb = _encode_frames(model, corpus["frames"][idx], size)
    labels = corpus["labels"][idx]
    res: dict[str, Any] = {"frames": int(len(idx))}
    sets = {"canonical": [subtask_instruction(s) for s in subtasks]}
    vr = REPHRASINGS["verb_replacement"]
    if all(s in vr for s in subtasks):
        sets["verb_replacement_variants"] = [vr[s] for s in subtasks]
    for name, texts in sets.items():
        with torch.no_grad():
            t = text_features(model, tokenizer(texts)).float().cpu().numpy()
        pred = (emb @ t.T).argmax(1)
        r = {"frame_accuracy": float((pred == labels).mean()) if len(idx) else float("nan"),
             "per_subtask": {s: float((pred[labels == i] == i).mean()) for i, s in enumerate(subtasks)
                             if (labels == i).any()},
             "texts": texts}
        # window-level: Phi_V(v_{t:t+H}) at every rendered step of each clip
        cids = corpus["clip_ids"][idx]
        hits = total = 0
        for c in np.unique(cids):
            sel = cids == c
            st = corpus["steps"][idx][sel]
            z = clip_embeddings_all(emb[sel], st, int(st.max()) + 1, H)[st]
            hits += int(((z @ t.T).argmax(1) == labels[sel]).sum())
            total += int(sel.sum())
        r["window_accuracy"] = hits / max(1, total)
        res[name] = r
    return res


def save_domain_checkpoint(path: str, model, model_cfg: dict, model_name: str, meta: dict | None = None) -> None:
    """The ``domain`` checkpoint format (``onis.clip.backbone.load_domain`` reads it), atomic."""
    from onis.train import save_checkpoint

    save_checkpoint(path, {"model_cfg": model_cfg, "model_name": model_name, "state_dict": model.state_dict(),
                           "meta": meta or {}})


def train_domain_clip(cfg, corpus_path: str, out_path: str, metrics_path: str, rec=None,
                      progress: bool = True) -> dict:
    """Stage ``train_domain_clip``: contrastive pretraining; writes domain.pt + metrics JSON.

    Deterministic: byte-identical outputs when rerun with the same threads on the same
    machine (docs/pipeline.md, "Determinism").  The returned metrics also hold the wall time
    (``training.seconds``, for the log and MLflow); the metrics JSON does not."""
    import torch

    was_deterministic = torch.are_deterministic_algorithms_enabled()
    # the gather tok_delta[row_of[tt]] backpropagates through index_put_(accumulate=True),
    # whose CPU kernel adds with atomics on several threads (float sums in a varying order)
    # unless deterministic algorithms are on (without the NaN fill of new tensors: see
    # onis.utils.seeding.deterministic_kernels; with it a quick step was 3.7x slower)
    from onis.utils.seeding import deterministic_kernels

    deterministic_kernels()
    try:
        return _train_domain_clip(cfg, corpus_path, out_path, metrics_path, rec, progress)
    finally:
        torch.use_deterministic_algorithms(was_deterministic)


def _train_domain_clip(cfg, corpus_path: str, out_path: str, metrics_path: str, rec, progress: bool) -> dict:
    import copy

    import torch

    from onis.clip.backbone import build_model, run_text_tower
    from onis.utils.io import atomic_write_json
    from open_clip.constants import OPENAI_DATASET_MEAN, OPENAI_DATASET_STD

    d = cfg.clip.domain
    H = cfg.skills.s_onis.clip_frames
    seed = d.seed
    t0 = time.time()
    corpus = load_corpus(corpus_path)
    subtasks = corpus["subtasks"]
    mcfg = domain_model_config(d)
    size = mcfg["vision_cfg"]["image_size"]
    model, tok, name = build_model(mcfg, "onis-domain", seed)
    caps = [captions(s) for s in subtasks]
    cap_tokens = [tok(c) for c in caps]
    train_idx = np.flatnonzero(~corpus["heldout"])
    labels_all = torch.as_tensor(corpus["labels"])
    frames_all = _resized_uint8(corpus["frames"], size)  # (N, S, S, 3) at the model's input size
    mean = torch.tensor(OPENAI_DATASET_MEAN).view(1, 3, 1, 1)
    std = torch.tensor(OPENAI_DATASET_STD).view(1, 3, 1, 1)
    gen = torch_generator(seed)
    bs = min(d.batch_size, len(train_idx))
    steps_per_epoch = max(1, len(train_idx) // bs)
    total = steps_per_epoch * d.epochs
    warm = min(d.warmup_steps, max(1, total // 5))
    # The token embedding has 49408 rows, of which the captions use ~100: train only those
    # rows (a delta table merged into the embedding at the end) -- the dense update of the
    # whole table would dominate a CPU step.
    used = torch.unique(torch.cat([t.flatten() for t in cap_tokens]))
    row_of = torch.full((model.token_embedding.num_embeddings,), len(used), dtype=torch.long)
    row_of[used] = torch.arange(len(used))
    model.token_embedding.weight.requires_grad_(False)
    tok_delta = torch.nn.Parameter(torch.zeros(len(used) + 1, model.token_embedding.embedding_dim))
    decay, no_decay = [], [tok_delta]
    for n_, p in model.named_parameters():
        if not p.requires_grad:
            continue
        (no_decay if p.ndim < 2 or "logit_scale" in n_ or "embedding" in n_ else decay).append(p)
    groups = [{"params": decay, "weight_decay": d.weight_decay},
              {"params": no_decay, "weight_decay": 0.0}]
    try:  # fused: the 49408-row token embedding makes the per-tensor update the bottleneck on CPU
        opt = torch.optim.AdamW(groups, lr=d.lr, betas=(0.9, 0.98), eps=1e-6, fused=True)
    except (RuntimeError, TypeError):  # pragma: no cover
        opt = torch.optim.AdamW(groups, lr=d.lr, betas=(0.9, 0.98), eps=1e-6, foreach=True)
    lr_at = lambda s: d.lr * (min(1.0, (s + 1) / warm) * 0.5 * (1 + math.cos(math.pi * min(1.0, s / total))))  # noqa: E731
    shift = max(0, size // 16)
    losses, epoch_losses = [], []
    bar = progress_bar(total=total, desc="train domain CLIP", unit="step", enabled=progress)
    step = 0
    timing.loop_started()
    t_loop = time.perf_counter()
    for ep in range(d.epochs):
        model.train()
        perm = train_idx[torch.randperm(len(train_idx), generator=gen).cpu().numpy()]
        el = []
        for b in range(steps_per_epoch):
            bi = perm[b * bs:(b + 1) * bs]
            lab = labels_all[bi]
            x = frames_all[bi].permute(0, 3, 1, 2).float().div_(255.0)
            x = (_augment(x, shift, gen) - mean) / std
            ci = [int(torch.randint(len(caps[int(l)]), (1,), generator=gen)) for l in lab]
            tt = torch.stack([cap_tokens[int(l)][c] for l, c in zip(lab, ci)])
            for g_ in opt.param_groups:
                g_["lr"] = lr_at(step)
            img = torch.nn.functional.normalize(model.encode_image(x), dim=-1)
            L = int(tt.argmax(dim=-1).max()) + 1
            tt = tt[:, :L]
            emb = model.token_embedding(tt) + tok_delta[row_of[tt]] * (row_of[tt] < len(used)).unsqueeze(-1)
            txt = run_text_tower(model, emb, tt.argmax(dim=-1))
            loss = label_aware_loss(img, txt, lab, model.logit_scale.exp())
            opt.zero_grad(set_to_none=True)
            loss.backward()
            torch.nn.utils.clip_grad_norm_([p for p in model.parameters() if p.requires_grad] + [tok_delta], 1.0)
            opt.step()
            with torch.no_grad():
                model.logit_scale.clamp_(0, math.log(100))
            lv = loss.item()
            losses.append(lv)
            el.append(lv)
            step += 1
            if bar is not None:
                bar.update(1)
                bar.set_postfix(loss=f"{np.mean(el):.3f}", refresh=False)
        epoch_losses.append(float(np.mean(el)))
        log.info("domain CLIP epoch %d/%d: loss %.4f (%.0fs)", ep + 1, d.epochs, epoch_losses[-1],
                 time.time() - t0)
    if bar is not None:
        bar.close()
    with torch.no_grad():
        model.token_embedding.weight[used] += tok_delta[:-1]
    model.token_embedding.weight.requires_grad_(True)
    train_s = time.time() - t0
    timing.report("updates", time.perf_counter() - t_loop)
    t_val = time.perf_counter()
    model.eval()
    held = evaluate_retrieval(model, tok, corpus, size, H)
    rng = np.random.default_rng(seed)
    tr_mask = np.zeros(len(corpus["labels"]), bool)
    tr_mask[rng.choice(train_idx, size=min(len(train_idx), max(1, int(corpus["heldout"].sum()))), replace=False)] = True
    train_eval = evaluate_retrieval(model, tok, corpus, size, H, tr_mask)
    timing.report("validation", time.perf_counter() - t_val)
    k = max(1, len(losses) // 10)
    metrics = {
        "backbone": "domain", "model_name": name, "model_cfg": mcfg,
        "corpus": {"clips": len(corpus["clips"]), "frames": int(len(corpus["labels"])),
                   "train_frames": int(len(train_idx)), "heldout_frames": int(corpus["heldout"].sum()),
                   "heldout_clips": sum(c["split"] == "heldout" for c in corpus["clips"]),
                   "captions_per_subtask": {s: len(c) for s, c in zip(subtasks, caps)}},
        "training": {"epochs": d.epochs, "steps": step, "batch_size": bs,
                     "loss_first": float(np.mean(losses[:k])), "loss_last": float(np.mean(losses[-k:])),
                     "epoch_losses": epoch_losses, "logit_scale": model.logit_scale.exp().item()},
        "heldout": held, "train_subset": train_eval,
        "zero_shot_heldout_frame_accuracy": held["canonical"]["frame_accuracy"],
        "zero_shot_heldout_window_accuracy": held["canonical"]["window_accuracy"],
        "H": H,
    }
    save_domain_checkpoint(out_path, model, mcfg, name, {"subtasks": subtasks, "seed": seed,
                                                         "corpus": os.fspath(corpus_path)})
    atomic_write_json(metrics_path, metrics)  # no wall time in the file: reruns give the same bytes
    metrics = copy.deepcopy(metrics)
    metrics["training"]["seconds"] = train_s
    if rec is not None:
        rec.log_curve("train_loss", list(range(len(losses))), losses)
        rec.log_metrics({"zero_shot_heldout_frame_accuracy": metrics["zero_shot_heldout_frame_accuracy"],
                         "zero_shot_heldout_window_accuracy": metrics["zero_shot_heldout_window_accuracy"],
                         "loss_first": metrics["training"]["loss_first"],
                         "loss_last": metrics["training"]["loss_last"], "train_seconds": train_s,
                         "train_subset_frame_accuracy": train_eval["canonical"]["frame_accuracy"]})
        if "verb_replacement_variants" in held:
            rec.log_metric("zero_shot_heldout_variant_frame_accuracy",
                           held["verb_replacement_variants"]["frame_accuracy"])
        rec.log_artifact(metrics_path)
    return metrics
