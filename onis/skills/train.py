"""A small deterministic training loop (Adam, tqdm progress, loss curves)."""

from __future__ import annotations

import logging
import time
from typing import Callable, Iterable

import torch

from onis.skills.common import _tqdm

log = logging.getLogger(__name__)


def fit(params: Iterable[torch.nn.Parameter], step_fn: Callable[[int], tuple[torch.Tensor, dict]],
        steps: int, lr: float, desc: str, select=None) -> dict[str, list[float]]:
    """Run ``steps`` Adam steps on ``step_fn(i) -> (loss, {name: float})``; ``select``
    (an :class:`onis.nn.averaging.Selection`) is stepped after every optimiser step (the
    caller calls its ``finish``).

    Returns the curves ``{"loss": [...], name: [...]}`` (one value per step)."""
    params = [p for p in params if p.requires_grad]
    opt = torch.optim.Adam(params, lr=lr)
    curves: dict[str, list[float]] = {"loss": []}
    t0 = time.time()
    bar = _tqdm(range(steps), desc=desc, unit="step")
    for i in bar:
        loss, parts = step_fn(i)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        if select is not None:
            select.step(i)
        curves["loss"].append(float(loss.detach()))
        for k, v in parts.items():
            curves.setdefault(k, []).append(float(v))
        if i % 25 == 0 or i == steps - 1:
            bar.set_postfix(loss=f"{curves['loss'][-1]:.4f}")
    log.info("%s: %d steps in %.1fs, loss %.4f -> %.4f", desc, steps, time.time() - t0,
             curves["loss"][0] if steps else float("nan"), curves["loss"][-1] if steps else float("nan"))
    return curves


def log_curves(rec, prefix: str, curves: dict[str, list[float]]) -> None:
    """Loss curves to MLflow (a per-step history, thinned) and the first/last values."""
    for k, vals in curves.items():
        if not vals:
            continue
        rec.log_curve(f"{prefix}.{k}", range(len(vals)), vals)
        rec.log_metric(f"{prefix}.{k}_first", vals[0])
        k_last = max(1, len(vals) // 20)  # mean of the last 5 %
        rec.log_metric(f"{prefix}.{k}_last", sum(vals[-k_last:]) / k_last)
