"""Small numeric helpers of the hot loops (the environment step, the scripted expert)."""
from __future__ import annotations

import numpy as np


def clip(x, lo, hi):
    """``np.clip(x, lo, hi)`` for small arrays: the same values (NaN kept) at a fifth of its call
    overhead (``np.clip``'s Python wrapper costs more than the clipping of a 3- or 4-vector)."""
    return np.minimum(np.maximum(x, lo), hi)
