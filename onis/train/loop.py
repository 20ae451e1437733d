"""The training loop every trainer of the pipeline runs (skills, dynamics, baselines).

:func:`fit` runs ``steps`` optimiser steps of ``step_fn(i) -> (loss, parts)``: one Adam per
parameter group (Algorithm 1 gives psi_enc, psi_dec and pi_tr their own learning rates),
a progress bar, the loss curves, and -- when a :class:`onis.train.Selection` is given -- the
EMA of the weights and the model selection by closed-loop rollouts after every step.
Determinism is the caller's :func:`onis.utils.seeding.setup_torch` (threads, deterministic
kernels, seeds) plus the seeded generators its ``step_fn`` draws batches with.
"""
from __future__ import annotations

import logging
import time
from typing import Callable, Iterable, Mapping, Sequence, Union

import torch

from onis.utils import timing
from onis.utils.device import precision as resolve_precision
from onis.utils.progress import progress as progress_bar

log = logging.getLogger(__name__)

Parts = Union[Mapping[str, float], Callable[[], Mapping[str, float]]]
Group = tuple[Iterable[torch.nn.Parameter], float]


def fit(groups: Sequence[Group], step_fn: Callable[[int], tuple[torch.Tensor, Parts]], steps: int, desc: str,
        select=None, record_every: int = 1, on_record: Callable[[dict], None] | None = None,
        progress: bool | None = None, weight_decay: float = 0.0, warmup_steps: int = 0,
        grad_clip: float = 0.0, precision: str = "fp32") -> dict[str, list[float]]:
    """Train: for each step ``i``, ``loss, parts = step_fn(i)``, zero the gradients, backward,
    one step of every optimiser, then ``select.step(i)`` (EMA + rollout selection; the caller
    calls ``select.finish()``).

    ``groups``: ``[(parameters, lr), ...]``, one Adam each (parameters without
    ``requires_grad`` are left out); ``weight_decay > 0``: AdamW (decoupled decay) instead,
    ``warmup_steps``: the learning rates rise linearly over the first steps, ``grad_clip > 0``:
    the gradient norm of all groups together is clipped (the reference Decision Transformer's
    optimiser; the defaults are plain Adam).  ``precision="bf16"``: the forward pass (``step_fn``)
    runs under bfloat16 autocast on the parameters' device (the weights, gradients and optimiser
    stay float32); ``"auto"``: bf16 where the device computes it natively, else float32
    (:func:`onis.utils.device.precision`).  When ``select`` says it has converged
    (``select.converged``, :class:`onis.train.Selection`) the loop stops early.  ``parts``: the named terms of the loss (floats), or a
    function that computes them, called only at the recorded steps.  Recorded: every
    ``record_every`` steps and the last one; ``on_record({"loss": ..., **parts})`` is called
    there.  ``progress``: None = a bar when stderr is a terminal (tqdm's rule), False = none.

    Returns the curves ``{"loss": [...], name: [...]}``, one value per recorded step."""
    groups = [([p for p in params if p.requires_grad], lr) for params, lr in groups]
    if weight_decay > 0:
        opts = [torch.optim.AdamW(params, lr=lr, weight_decay=weight_decay) for params, lr in groups]
    else:
        opts = [torch.optim.Adam(params, lr=lr) for params, lr in groups]
    warm = max(0, int(warmup_steps))
    scheds = [torch.optim.lr_scheduler.LambdaLR(o, lambda i: min(1.0, (i + 1) / warm)) for o in opts] if warm else []
    clipped = [p for params, _ in groups for p in params] if grad_clip > 0 else []
    every = max(1, int(record_every))
    device = next((p.device.type for params, _ in groups for p in params), "cpu")
    spec, precision = precision, resolve_precision(precision, device)
    if spec != precision:
        log.info("%s: precision %s -> %s on %s", desc, spec, precision, device)
    cast = lambda: torch.autocast(device, dtype=torch.bfloat16, enabled=precision == "bf16")  # noqa: E731
    curves: dict[str, list[float]] = {"loss": []}
    timing.loop_started()
    t0 = time.perf_counter()
    v0 = select.seconds if select is not None else 0.0
    bar = progress_bar(range(steps), desc=desc, unit="step", disable=None if progress is None else not progress)
    for i in bar:
        with cast():
            loss, parts = step_fn(i)
        loss = loss.float()
        for o in opts:
            o.zero_grad(set_to_none=True)
        loss.backward()
        if clipped:
            torch.nn.utils.clip_grad_norm_(clipped, grad_clip)
        for o in opts:
            o.step()
        for sc in scheds:
            sc.step()
        stop = select is not None and (select.step(i) is not None) and select.converged
        if stop:
            steps = i + 1
        if i % every == 0 or i == steps - 1:
            row = {"loss": float(loss.detach()), **(parts() if callable(parts) else parts)}
            for k, v in row.items():
                curves.setdefault(k, []).append(v)
            if on_record is not None:
                on_record(row)
            if i % 25 == 0 or i == steps - 1 or every > 1:
                bar.set_postfix(loss=f"{row['loss']:.4f}")
        if stop:
            log.info("%s: converged at step %d (validation)", desc, steps)
            break
    elapsed = time.perf_counter() - t0
    timing.report("updates", elapsed - ((select.seconds - v0) if select is not None else 0.0))
    log.info("%s: %d steps in %.1fs, loss %.4f -> %.4f", desc, steps, elapsed,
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
