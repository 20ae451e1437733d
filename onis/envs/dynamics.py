"""Hidden time-varying dynamics of the paper (Appendix A, `eqn:nonstationarity`).

    w_t   = m + 0.25 b sin(rho_t)
    rho_t = w_{t-1} + 0.75 pi z_t,     z_t ~ N(0, 1),     w_0 = l

The environment executes ``a_t + w_scale * w_t`` on the three end-effector dimensions
(clipped to the action bounds); the gripper is not perturbed.  ``w_scale`` (default 0.8,
``env.w_scale`` in params.yaml) is our choice of units, measured with
``benchmarks/bench_env.py``: the expert that knows w_t and compensates it,
``clip(a - w_scale w_t)``, still completes the tasks at every level (largest offset
0.8 * (0.45 + 0.5) = 0.76 of the action range), while the same expert without
compensation loses about a third of its subtasks at the high level.  The hand displacement
of a step is ``(a_t + w_scale w_t) / 100`` m, so w_t is identifiable from a few (s, a) pairs:
what the dynamics encoder is for.

Training data: b = 0 and 13 values of m in [-0.3, 0.3] (with l = m, so w is constant).
Evaluation: m ~ U[-0.45, 0.45] per episode, b by level.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, asdict

import numpy as np

from onis.constants import LEVELS

__all__ = ["DynamicsParams", "TRAIN_M_VALUES", "LEVELS", "LEVEL_B_RANGES", "EVAL_M_RANGE",
           "training_configs", "sample_eval_dynamics", "WProcess"]

TRAIN_M_VALUES: tuple[float, ...] = tuple(round(-0.3 + 0.05 * i, 2) for i in range(13))
LEVEL_B_RANGES: dict[str, tuple[float, float]] = {
    "stationary": (0.0, 0.0),
    "low": (1.0, 4.0 / 3.0),
    "medium": (4.0 / 3.0, 5.0 / 3.0),
    "high": (5.0 / 3.0, 2.0),
}
EVAL_M_RANGE = (-0.45, 0.45)
M_LIMIT = 1.0     # |m| and |l| allowed at construction
B_LIMIT = 2.0     # 0 <= b <= B_LIMIT


@dataclass(frozen=True)
class DynamicsParams:
    """Parameters (m, b, l) of one dynamics configuration."""

    m: float
    b: float = 0.0
    l: float | None = None   # w_0; None means l = m

    def __post_init__(self):
        for key, val, lo, hi in (("m", self.m, -M_LIMIT, M_LIMIT), ("b", self.b, 0.0, B_LIMIT)):
            if not (isinstance(val, (int, float)) and math.isfinite(val) and lo <= val <= hi):
                raise ValueError(f"dynamics parameter {key} = {val!r} out of range [{lo}, {hi}]")
        if self.l is not None and not (math.isfinite(self.l) and -M_LIMIT <= self.l <= M_LIMIT):
            raise ValueError(f"dynamics parameter l = {self.l!r} out of range [{-M_LIMIT}, {M_LIMIT}]")

    @property
    def w0(self) -> float:
        return self.m if self.l is None else self.l

    def as_dict(self) -> dict:
        d = asdict(self)
        d["l"] = self.w0
        return d


def training_configs(m_values=TRAIN_M_VALUES) -> list[DynamicsParams]:
    """The 13 stationary training configurations (b = 0, l = m)."""
    return [DynamicsParams(m=float(m), b=0.0) for m in m_values]


def sample_eval_dynamics(level: str, rng: np.random.Generator,
                         m_range: tuple[float, float] = EVAL_M_RANGE,
                         levels: dict | None = None) -> DynamicsParams:
    """Sample (m, b) for one evaluation episode at a non-stationarity level.

    ``m_range`` and ``levels`` (level -> (b_lo, b_hi)) default to the paper's values; the
    pipeline passes ``dynamics.eval_m`` and ``dynamics.levels`` from params.yaml.
    """
    levels = LEVEL_B_RANGES if levels is None else levels
    if level not in levels:
        raise ValueError(f"unknown dynamics level {level!r}; choose one of {list(levels)}")
    m = float(rng.uniform(*m_range))
    lo, hi = levels[level]
    b = float(rng.uniform(lo, hi)) if hi > 0 else 0.0
    return DynamicsParams(m=m, b=b)


class WProcess:
    """The w_t sequence of one episode.  ``current`` is the w that the next step adds."""

    def __init__(self, params: DynamicsParams, rng: np.random.Generator):
        self.params = params
        self.rng = rng
        self.t = 0
        self.current = float(params.w0)

    def advance(self) -> float:
        """Return the w used by this step and move to w_{t+1}."""
        used = self.current
        p = self.params
        if p.b == 0.0:
            nxt = p.m            # sin term vanishes; no draw needed (same sequence as b=0 draws)
        else:
            rho = used + 0.75 * math.pi * float(self.rng.standard_normal())
            nxt = p.m + 0.25 * p.b * math.sin(rho)
        self.current = float(nxt)
        self.t += 1
        return used
