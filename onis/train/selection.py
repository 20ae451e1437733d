"""The deployed weights of a training run (shared by Algorithm 1, the skills and the baselines):
an exponential moving average of the weights and model selection by a closed-loop score.

* :class:`WeightAverage`: the EMA of some modules' parameters, with the usual warm-up
  (decay ``min(decay, (1 + n) / (10 + n))`` after n updates, so a short run is not dominated
  by its initial weights); decay 0 = off (the trained weights are deployed).
* :class:`Selection`: every ``every`` steps (and at the last step) the deployable weights
  (the EMA's where there is one) are scored by ``validate(copies) -> float``; the best-scoring
  weights are the run's result (ties: the earliest).  ``every = 0`` or no ``validate``: off.
  ``converge_delta``: the run has converged (``converged``, :func:`onis.train.fit` stops) once two
  consecutive scores differ by less than it, from ``min_steps`` updates on.
"""
from __future__ import annotations

import copy
import time
from typing import Callable, Sequence

import torch

from onis.utils import timing

__all__ = ["WeightAverage", "Selection", "ema_update"]


def ema_update(decay: float):
    """The EMA step ``p_avg + (p - p_avg) (1 - d)``, d = min(decay, (1 + n) / (10 + n))."""
    def avg(p_avg, p, n):
        d = min(decay, (1.0 + float(n)) / (10.0 + float(n)))
        return p_avg + (p - p_avg) * (1.0 - d)

    return avg


class WeightAverage:
    def __init__(self, modules: Sequence[torch.nn.Module], decay: float):
        self.modules = tuple(modules)
        self.avg = [torch.optim.swa_utils.AveragedModel(m, avg_fn=ema_update(decay)) for m in self.modules] \
            if decay > 0 else None

    def update(self) -> None:
        if self.avg is not None:
            for a, m in zip(self.avg, self.modules):
                a.update_parameters(m)

    def deployed(self) -> tuple:
        """Copies of the modules with the deployed weights (the EMA's parameters where there is
        an EMA; buffers stay the trained ones), in eval mode."""
        out = tuple(copy.deepcopy(m) for m in self.modules)
        if self.avg is not None:
            with torch.no_grad():
                for a, m in zip(self.avg, out):
                    for p_avg, p in zip(a.module.parameters(), m.parameters()):
                        p.copy_(p_avg)
        for m in out:
            m.eval()
        return out


class Selection:
    """EMA + rollout selection around a training loop: call :meth:`step` after each optimiser
    step, :meth:`finish` at the end (it loads the result into the modules, in eval mode)."""

    def __init__(self, modules: Sequence[torch.nn.Module], steps: int, ema: float = 0.0, every: int = 0,
                 validate: Callable[[tuple], float] | None = None,
                 on_score: Callable[[int, float, tuple], None] | None = None,
                 converge_delta: float | None = None, min_steps: int = 0):
        self.modules, self.steps = tuple(modules), int(steps)
        self.converge_delta, self.min_steps = converge_delta, int(min_steps or 0)
        self.converged = False   # set by step(): two consecutive scores within converge_delta
        self.average = WeightAverage(self.modules, ema)
        self.every = int(every) if validate is not None else 0
        self.validate, self.on_score = validate, on_score
        self.best: tuple[float, int, list] | None = None
        self.history: dict = {"val_step": [], "val_score": []}
        self.seconds = 0.0   # wall time of the validations (onis.utils.timing: "validation")

    def step(self, i: int) -> float | None:
        """After optimiser step ``i`` (0-based): update the EMA; validate when due (the score)."""
        self.average.update()
        if not self.every or not ((i + 1) % self.every == 0 or i == self.steps - 1):
            return None
        t0 = time.perf_counter()
        snap = self.average.deployed()
        score = float(self.validate(snap))
        dt = time.perf_counter() - t0
        self.seconds += dt
        timing.report("validation", dt)
        self.history["val_step"].append(i + 1)
        self.history["val_score"].append(score)
        if self.best is None or score > self.best[0]:
            self.best = (score, i + 1, [m.state_dict() for m in snap])
        if self.on_score:
            self.on_score(i + 1, score, self.best[:2])
        v = self.history["val_score"]
        self.converged = (bool(self.converge_delta) and i + 1 >= self.min_steps and len(v) >= 2
                          and abs(v[-1] - v[-2]) < self.converge_delta)
        return score

    def finish(self) -> dict:
        """Load the result into the modules; the history (``val_step``, ``val_score``, and
        ``selected_step`` when selection ran)."""
        final = self.average.deployed()
        with torch.no_grad():
            for m, f in zip(self.modules, final):
                m.load_state_dict(f.state_dict())
            if self.best is not None:
                for m, sd in zip(self.modules, self.best[2]):
                    m.load_state_dict(sd)
        for m in self.modules:
            m.eval()
        out = dict(self.history)
        if self.best is not None:
            out["selected_step"] = self.best[1]
        return out
