"""Corrupted video demonstrations: the paper's ``noisyvisual`` use case (Appendix "Use Case
Experiment Details", after Buslaev et al.'s albumentations), applied to every frame before
the CLIP image encoder sees it.  The corruptions are torchvision's (``transforms.v2``):

* ``color_jitter``: ``ColorJitter`` -- brightness, contrast and saturation factors drawn from
  U[1 - b, 1 + b] (b = 0.1) and a hue shift from U[-h, h] (h = 0.025), fresh for every frame.
* ``gaussian_noise``: ``functional.gaussian_noise`` -- per frame a variance v ~ U[1, 10] (on
  0-255 pixels), then noise N(mean 1, v) on every pixel and channel, clipped to [0, 255].
* ``cutout``: ``RandomErasing`` -- 16 squares of 4 x 4 px at the paper's 224 px render (the side
  scales with the render size: ``round(4 * size / 224)``, at least 1 px), set to 0, placed
  uniformly at random in every frame (they may overlap).
* ``combined``: the three above, in this order, on every frame (the noise levels of the
  real-world stand-in, ``tbl: realworld_noisy_finetune``; its "very noisy" doubles the settings).

Every draw comes from torch's generator seeded by ``derive_seed(seed, "video_noise", kind,
key)`` (``key``: the demonstration's name) inside ``torch.random.fork_rng``, so a corrupted
demonstration is a pure function of (frames, params, key) and the caller's RNG is untouched.
The settings are the ``video_noise`` section of params.yaml; ``kind: none`` is the identity.
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from onis.constants import VIDEO_NOISE_KINDS
from onis.utils.seeding import derive_seed

# kind "combined": every corruption, in this order, on every frame (the stand-in's noise levels)
COMBINED: tuple[str, ...] = ("color_jitter", "gaussian_noise", "cutout")

__all__ = ["COMBINED", "VIDEO_NOISE_KINDS", "cutout_side", "corrupt_frames", "video_noise_from_cfg"]


def cutout_side(size: int, p) -> int:
    """The cutout squares' side (px) at render size ``size``."""
    return max(1, int(round(int(p.cutout_size) * int(size) / int(p.cutout_at))))


def _transform(kind: str, p, height: int, width: int):
    import torch
    from torchvision.transforms import v2

    if kind == "color_jitter":
        return v2.ColorJitter(brightness=float(p.brightness), contrast=float(p.contrast),
                              saturation=float(p.saturation), hue=float(p.hue))
    if kind == "gaussian_noise":
        lo, hi = (float(x) for x in p.gaussian_variance)
        mean = float(p.gaussian_mean) / 255.0

        def noise(img):
            var = float(torch.empty(()).uniform_(lo, hi))
            x = v2.functional.to_dtype(img, torch.float32, scale=True)
            x = v2.functional.gaussian_noise(x, mean=mean, sigma=math.sqrt(var) / 255.0, clip=True)
            return v2.functional.to_dtype(x, torch.uint8, scale=True)

        return noise
    if kind == "cutout":
        side = cutout_side(height, p)
        erase = v2.RandomErasing(p=1.0, scale=(side * side / (height * width),) * 2, ratio=(1.0, 1.0), value=0)

        def cutout(img):
            for _ in range(int(p.cutout_squares)):
                img = erase(img)
            return img

        return cutout
    raise ValueError(f"video_noise.kind = {kind!r}: allowed {', '.join(VIDEO_NOISE_KINDS)}")


def corrupt_frames(frames: np.ndarray, p, key: Any) -> np.ndarray:
    """``frames`` (N, H, W, 3) uint8 corrupted by ``p.kind`` (a copy; ``none``: unchanged)."""
    kind = str(p.kind)
    frames = np.asarray(frames)
    if kind == "none" or len(frames) == 0:
        return frames
    if frames.dtype != np.uint8 or frames.ndim != 4 or frames.shape[-1] != 3:
        raise ValueError(f"frames: expected (N, H, W, 3) uint8, got {frames.shape} {frames.dtype}")
    import torch

    parts = COMBINED if kind == "combined" else (kind,)
    tfs = [_transform(k, p, frames.shape[1], frames.shape[2]) for k in parts]

    def tf(img):
        for t in tfs:
            img = t(img)
        return img

    x = torch.from_numpy(np.ascontiguousarray(frames)).permute(0, 3, 1, 2)
    # on the CPU whatever the stage's device (onis.utils.device): the same noise on every machine
    with torch.device("cpu"), torch.random.fork_rng(devices=[]):
        torch.manual_seed(derive_seed(int(p.seed), "video_noise", kind, str(key)))
        out = torch.stack([tf(f) for f in x])
    return out.permute(0, 2, 3, 1).contiguous().numpy()


def video_noise_from_cfg(cfg, kind: str | None = None):
    """The ``video_noise`` section of ``cfg``, its kind replaced by ``kind`` when given."""
    import dataclasses

    p = cfg.video_noise
    if kind is not None:
        if kind not in VIDEO_NOISE_KINDS:
            raise ValueError(f"noise kind {kind!r}: allowed {', '.join(VIDEO_NOISE_KINDS)}")
        p = dataclasses.replace(p, kind=kind)
    return p
