"""Frame embeddings of the dataset files, and the video clip embedding Phi_V(v_{t:t+H}).

Stage ``embed_frames`` (one job per dataset file) writes ``results/clip/emb_<name>.h5``::

    /                   attrs: schema ("onis-clip-emb/1"), backbone, backbone_model,
                               weights_sha256, embed_dim, image_size, source (dataset path),
                               source_sha256, kind (train | annotated | eval_demos),
                               config_id, n_episodes, video_noise (the corruption of the
                               frames before embedding: none | color_jitter | ... ; onis.clip.noise)
    /data/demo_<i>      attrs: num_samples (T), backbone, weights_sha256
      frame_emb         float16 (F, D)  L2-normalised image embedding of obs/frames[j]
      frame_index       int32   (F,)    copied from the dataset: step of frame j

The episode keys are the dataset's.  ``clip_embedding(frame_emb, frame_index, t, H)`` is
the paper's Phi_V(v_{t:t+H}): the normalised mean of the embeddings of the frames whose
step lies in [t, t+H) (H = ``skills.s_onis.clip_frames`` = 30 steps); when no frame falls
in the window (only past the last rendered frame), the last frame at or before t is used.
``clip_embeddings_all`` computes it for every t in [0, T) at once (cumulative sums).
"""
from __future__ import annotations

import logging
import json
import os
import time
from typing import Iterator

import numpy as np

log = logging.getLogger(__name__)

EMB_SCHEMA = "onis-clip-emb/1"


# --------------------------------------------------------------------------- Phi_V
def _window(frame_index: np.ndarray, t: np.ndarray, H: int):
    lo = np.searchsorted(frame_index, t, side="left")
    hi = np.searchsorted(frame_index, t + H, side="left")
    return lo, hi


def _normalize(x: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(x, axis=-1, keepdims=True)
    return x / np.maximum(n, 1e-12)


def clip_embedding(frame_emb: np.ndarray, frame_index: np.ndarray, t: int, H: int) -> np.ndarray:
    """Phi_V(v_{t:t+H}): normalised mean of the frame embeddings with step in [t, t+H), (D,)."""
    fi = np.asarray(frame_index)
    lo, hi = _window(fi, np.asarray([int(t)]), int(H))
    lo, hi = int(lo[0]), int(hi[0])
    if hi > lo:
        z = np.asarray(frame_emb[lo:hi], np.float32).mean(axis=0)
    else:
        z = np.asarray(frame_emb[max(lo - 1, 0)], np.float32)
    return _normalize(z)


def clip_embeddings_all(frame_emb: np.ndarray, frame_index: np.ndarray, T: int, H: int) -> np.ndarray:
    """Phi_V(v_{t:t+H}) for every t in [0, T): float32 (T, D)."""
    e = np.asarray(frame_emb, np.float32)
    fi = np.asarray(frame_index)
    t = np.arange(int(T))
    lo, hi = _window(fi, t, int(H))
    cs = np.concatenate([np.zeros((1, e.shape[1]), np.float64), np.cumsum(e, axis=0, dtype=np.float64)])
    cnt = (hi - lo)[:, None]
    mean = (cs[hi] - cs[lo]) / np.maximum(cnt, 1)
    empty = cnt[:, 0] == 0
    if empty.any():
        mean[empty] = e[np.maximum(lo[empty] - 1, 0)]
    return _normalize(mean.astype(np.float32))


# --------------------------------------------------------------------------- the deployment domain
def deployment_domain(cfg) -> tuple:
    """(visual shift or None, video_noise section or None) of params ``domain_shift`` / ``video_noise``."""
    from onis.envs.visual_shift import VisualShift

    return VisualShift.from_cfg(cfg.domain_shift), (cfg.video_noise if cfg.video_noise.kind != "none" else None)


def deployment_frames(ep, key: str, visual_shift=None, noise=None, cfg=None) -> np.ndarray:
    """The frames of HDF5 episode group ``ep`` as the deployment domain shows them: re-rendered in
    ``visual_shift`` (:func:`onis.data.replay.replay_frames`, with ``cfg.env``; None: the recorded
    frames), then corrupted by ``noise`` (``onis.clip.noise``, its draws seeded by ``key``)."""
    from onis.clip.noise import corrupt_frames
    from onis.data.replay import replay_frames

    frames = ep["obs/frames"][()] if visual_shift is None else replay_frames(cfg, ep, visual_shift)
    return frames if noise is None else corrupt_frames(frames, noise, key)


# --------------------------------------------------------------------------- files
def embed_dataset(backbone, data_path: str, out_path: str, batch: int = 256, progress: bool = True,
                  noise=None, visual_shift=None, cfg=None) -> dict:
    """Embed every frame of dataset ``data_path`` into ``out_path`` (atomic).  The deployment
    domain of the eval demonstrations: ``visual_shift`` (:class:`onis.envs.visual_shift.VisualShift`)
    re-renders each episode in a shifted visual domain first (:func:`onis.data.replay.replay_frames`,
    with ``cfg.env``); ``noise``, a ``video_noise`` section (``onis.clip.noise``), then corrupts
    the frames (:func:`deployment_frames`)."""
    import h5py

    from onis.clip.backbone import sha256_file
    from onis.utils.io import atomic_path

    t0 = time.time()
    n_frames = 0
    with h5py.File(data_path, "r") as src:
        keys = sorted(src["data"].keys(), key=lambda k: int(k.split("_")[-1]))
        bar = _bar(len(keys), os.path.basename(out_path), progress)
        with atomic_path(out_path) as tmp, h5py.File(tmp, "w", track_order=True) as f:
            ra = src.attrs
            f.attrs["schema"] = EMB_SCHEMA
            f.attrs["backbone"] = backbone.name
            f.attrs["backbone_model"] = backbone.model_name
            f.attrs["weights_sha256"] = backbone.weights_sha256
            f.attrs["embed_dim"] = backbone.embed_dim
            f.attrs["image_size"] = backbone.image_size
            f.attrs["source"] = os.fspath(data_path)
            f.attrs["source_sha256"] = sha256_file(data_path)
            f.attrs["kind"] = str(ra.get("kind", ""))
            f.attrs["config_id"] = int(ra.get("config_id", -1))
            f.attrs["n_episodes"] = len(keys)
            f.attrs["video_noise"] = "none" if noise is None else str(noise.kind)
            f.attrs["domain_shift"] = "none" if visual_shift is None else json.dumps(visual_shift.as_dict(),
                                                                                    sort_keys=True)
            g = f.create_group("data")
            for k in keys:
                ep = src["data"][k]
                frames = deployment_frames(ep, k, visual_shift, noise, cfg)
                fi = ep["frame_index"][()].astype(np.int32)
                emb = backbone.encode_images(frames, batch=batch) if len(frames) else \
                    np.zeros((0, backbone.embed_dim), np.float32)
                d = g.create_group(k)
                d.attrs["num_samples"] = int(ep.attrs["num_samples"])
                d.attrs["backbone"] = backbone.name
                d.attrs["weights_sha256"] = backbone.weights_sha256
                d.create_dataset("frame_emb", data=emb.astype(np.float16), track_times=False)
                d.create_dataset("frame_index", data=fi, track_times=False)
                n_frames += len(frames)
                if bar is not None:
                    bar.update(1)
                    bar.set_postfix(frames=n_frames, refresh=False)
            if bar is not None:
                bar.close()
    dt = time.time() - t0
    return {"episodes": len(keys), "frames": n_frames, "seconds": dt, "frames_per_s": n_frames / max(dt, 1e-9)}


# --------------------------------------------------------------------------- reading
class Embeddings:
    """Frame embeddings of one dataset file (``results/clip/emb_*.h5``), lazily opened."""

    def __init__(self, path: str):
        import h5py

        self.path = path
        self._f = h5py.File(path, "r")

    def frames(self, key: str) -> tuple[np.ndarray, np.ndarray]:
        g = self._f["data"][key]
        return g["frame_emb"][()].astype(np.float32), g["frame_index"][()].astype(np.int64)

    @property
    def attrs(self) -> dict:
        return {k: (v.decode() if isinstance(v, bytes) else v) for k, v in self._f.attrs.items()}

    def close(self):
        try:
            self._f.close()
        except Exception:  # pragma: no cover
            pass


def clip_window_embeddings(frame_emb: np.ndarray, frame_index: np.ndarray, T: int, H: int) -> np.ndarray:
    """Phi_V(v_{t:t+H}) for every step (onis.clip.embed), float32 (T, D)."""
    out = clip_embeddings_all(frame_emb, frame_index, T, H)
    out = out.detach().cpu().numpy() if hasattr(out, "detach") else np.asarray(out)
    return out.astype(np.float32)


def video_tokens(frame_emb: np.ndarray, n_tokens: int) -> np.ndarray:
    """Phi_V(v_{0:T'}) as ``n_tokens`` ordered tokens: the frames cut into n_tokens
    contiguous chunks, each the normalised mean of its frame embeddings (n_tokens, D).
    (One token would lose the order of the subtasks, which is all that tells the 24
    orders of the same four subtasks apart.)"""
    F = frame_emb.shape[0]
    chunks = np.array_split(np.arange(F), n_tokens) if F >= n_tokens else [np.arange(F)] * n_tokens
    toks = np.stack([frame_emb[c].mean(0) if len(c) else frame_emb.mean(0) for c in chunks])
    return (toks / np.maximum(np.linalg.norm(toks, axis=1, keepdims=True), 1e-8)).astype(np.float32)


def read_embeddings(path: str, keys=None) -> Iterator[tuple[str, np.ndarray, np.ndarray, int]]:
    """Yield ``(episode_key, frame_emb float32 (F, D), frame_index int32 (F,), T)``."""
    import h5py

    with h5py.File(path, "r") as f:
        if f.attrs.get("schema") != EMB_SCHEMA:
            raise ValueError(f"{path}: not an onis CLIP embedding file (schema {f.attrs.get('schema')!r})")
        ks = keys if keys is not None else sorted(f["data"].keys(), key=lambda k: int(k.split("_")[-1]))
        for k in ks:
            d = f["data"][k]
            yield k, d["frame_emb"][()].astype(np.float32), d["frame_index"][()], int(d.attrs["num_samples"])


def embedding_info(path: str) -> dict:
    import h5py

    with h5py.File(path, "r") as f:
        return {k: (v.item() if hasattr(v, "item") else v) for k, v in f.attrs.items()}


def _bar(total: int, desc: str, enabled: bool):
    from onis.utils.progress import progress

    return progress(total=total, desc=desc, unit="ep", enabled=enabled)
