"""Where a stage's wall time goes, from the stage's own timers.

Every stage command runs inside :func:`stage_clock` (``onis.cli.base.tracked``); the code that
knows what it is doing reports into the current clock:

* ``updates``: the optimiser steps of a training loop (:func:`onis.train.fit`, the domain CLIP's
  loop), without the validation inside it;
* ``validation``: model selection by rollouts (:class:`onis.train.Selection`) and held-out
  evaluations a trainer runs;
* ``saving``: writing checkpoints (:func:`onis.train.save_checkpoint`);
* ``setup``: from the stage's start to its first training loop (loading data, building models;
  a stage without a training loop has none);
* ``other``: the rest (statistics after training, evaluation rollouts of an evaluation stage, ...).

The split is logged as one line ``stage time: {json}`` (read by ``benchmarks/bench_training.py``
and ``tools/time_budget.py``) and sent to MLflow as ``time_<part>_s``.  Without a current clock
(a library call, a test) reporting does nothing.
"""
from __future__ import annotations

import contextlib
import json
import re
import time

PARTS = ("setup", "updates", "validation", "saving", "other")
_LINE = re.compile(r"stage time: (\{.*\})\s*$")

_current: "StageClock | None" = None


class StageClock:
    def __init__(self):
        self.t0 = time.perf_counter()
        self.first_loop: float | None = None
        self.parts = {p: 0.0 for p in PARTS if p not in ("setup", "other")}

    def add(self, part: str, seconds: float) -> None:
        if part not in self.parts:
            raise ValueError(f"unknown stage-time part {part!r}; allowed: {sorted(self.parts)}")
        self.parts[part] += float(seconds)

    def loop_started(self) -> None:
        if self.first_loop is None:
            self.first_loop = time.perf_counter()

    def summary(self) -> dict[str, float]:
        """``{"total": s, "setup": s, "updates": s, "validation": s, "saving": s, "other": s}``."""
        now = time.perf_counter()
        total = now - self.t0
        setup = (self.first_loop - self.t0) if self.first_loop is not None else 0.0
        out = {"total": total, "setup": setup, **self.parts}
        out["other"] = max(0.0, total - sum(v for k, v in out.items() if k != "total"))
        return {k: round(v, 3) for k, v in out.items()}


@contextlib.contextmanager
def stage_clock():
    """The current stage's clock for the duration of the block (nested blocks: the inner one)."""
    global _current
    prev, _current = _current, StageClock()
    try:
        yield _current
    finally:
        _current = prev


def report(part: str, seconds: float) -> None:
    """Add ``seconds`` to ``part`` of the current stage's clock (none: nothing)."""
    if _current is not None:
        _current.add(part, seconds)


def loop_started() -> None:
    """A training loop starts: the stage's setup ends here (the first time)."""
    if _current is not None:
        _current.loop_started()


def log_line(split: dict) -> str:
    return "stage time: " + json.dumps(split, sort_keys=True)


def parse_log(text: str) -> dict | None:
    """The last ``stage time`` split in a stage's log text (None: none)."""
    found = None
    for line in text.splitlines():
        m = _LINE.search(line)
        if m:
            found = json.loads(m.group(1))
    return found
