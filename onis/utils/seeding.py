"""Seeding: one integer seed in params.yaml, derived sub-seeds per purpose.

``derive_seed(base, "generate_data", config_id, task_id)`` gives a stable 32-bit seed
(independent of Python's hash randomisation), so that each job of the pipeline gets
its own reproducible stream no matter the order or parallelism jobs run in.
"""

from __future__ import annotations

import hashlib
import os
import random
from typing import Any


def derive_seed(base: int, *keys: Any) -> int:
    """Stable 32-bit seed from ``base`` and any str/int keys."""
    h = hashlib.sha256(repr((int(base),) + tuple(str(k) for k in keys)).encode())
    return int.from_bytes(h.digest()[:4], "little")


def make_rng(base: int, *keys: Any):
    """``numpy.random.Generator`` seeded with ``derive_seed(base, *keys)``."""
    import numpy as np

    return np.random.default_rng(derive_seed(base, *keys))


def seed_everything(seed: int) -> None:
    """Seed ``random``, numpy's global RNG and torch (if installed)."""
    os.environ["PYTHONHASHSEED"] = str(seed)
    random.seed(seed)
    try:
        import numpy as np

        np.random.seed(seed % (2**32))
    except ImportError:  # pragma: no cover
        pass
    try:
        import torch  # noqa: F401
    except ImportError:
        return
    torch.manual_seed(seed)


# cuBLAS needs a fixed workspace for deterministic matmuls; torch raises at the first cuBLAS call
# under deterministic algorithms without it, and cuBLAS reads it when its handle is created
CUBLAS_WORKSPACE = ":4096:8"


def deterministic_kernels(on: bool = True) -> None:
    """``torch.use_deterministic_algorithms`` WITHOUT its NaN-filling of every new tensor
    (``torch.utils.deterministic.fill_uninitialized_memory``): the filling only guards against
    reading uninitialised memory, changes no result of correct code, and made a quick
    ``train_domain_clip`` step 3.7x slower (3.64 vs 0.97 s on one thread, same losses).

    On: ``CUBLAS_WORKSPACE_CONFIG`` is set first (a value the user set is kept), before anything
    here touches CUDA."""
    if on:
        os.environ.setdefault("CUBLAS_WORKSPACE_CONFIG", CUBLAS_WORKSPACE)
    import torch
    import torch.utils.deterministic

    torch.use_deterministic_algorithms(on)
    torch.utils.deterministic.fill_uninitialized_memory = False


def setup_torch(threads: int, seed: int) -> None:
    """A torch stage's start: its thread count, deterministic kernels, every RNG seeded."""
    import torch

    torch.set_num_threads(max(1, int(threads)))
    deterministic_kernels()
    seed_everything(seed)
