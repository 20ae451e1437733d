"""Checkpoints: a trained model's ``torch.save`` blob, written atomically (a reader sees
the old file or the whole new one; the bytes are those of ``torch.save``)."""
from __future__ import annotations


def save_checkpoint(path: str, blob: dict) -> None:
    import time

    import torch

    from onis.utils import timing
    from onis.utils.io import atomic_path

    t0 = time.perf_counter()
    with atomic_path(path) as tmp:
        torch.save(blob, tmp)
    timing.report("saving", time.perf_counter() - t0)
