"""The registry of the paper's baselines: one entry per trained model, one interface per
family.  Names only at import (no torch): the pipeline reads it to build its stages.

A family module (``onis.baselines.<family>``: ``bcz``, ``dt``, ``spirl``) provides

    KIND                                   checkpoint kind
    build(cfg, ts, spec) -> model          from params.yaml's ``baselines.<family>`` and the train set
    train(model, ts, spec, batch, steps, lr, seed) -> curves
    load(path) -> (model, checkpoint)
    policy(model, modality, demo_of, text_embed) -> BatchPolicy   (acts through the harness)

and ``spec`` (a :class:`Baseline`) says what the model is conditioned on.
"""
from __future__ import annotations

import importlib
from dataclasses import dataclass

__all__ = ["Baseline", "BASELINES", "baseline"]


@dataclass(frozen=True)
class Baseline:
    name: str               # checkpoint results/baselines/<name>.pt
    family: str             # module onis.baselines.<family>: bcz | dt | spirl
    modalities: tuple       # modalities it is evaluated in
    train_modality: str | None  # conditioning it is trained with (None: both, BC-Z)
    methods: tuple          # the paper's column name per modality (same order)
    multigame: bool = False

    def method(self, modality: str) -> str:
        return self.methods[self.modalities.index(modality)]

    @property
    def eval_name(self) -> str:
        """``<eval_name>_<modality>`` names its evaluation stages and results (``dt``, ``bcz``, ...)."""
        return self.name if self.train_modality is None else self.name[: -len(self.train_modality) - 1]

    @property
    def module(self):
        """The family module (imports torch)."""
        return importlib.import_module(f"onis.baselines.{self.family}")


BASELINES: dict[str, Baseline] = {b.name: b for b in (
    Baseline("bcz", "bcz", ("video", "language"), None, ("BC-Z", "BC-Z")),
    Baseline("dt_video", "dt", ("video",), "video", ("V-DT",)),
    Baseline("dt_language", "dt", ("language",), "language", ("L-DT",)),
    Baseline("mgdt_language", "dt", ("language",), "language", ("Multi-DT",), multigame=True),
    Baseline("spirl_video", "spirl", ("video",), "video", ("V-SPiRL",)),
    Baseline("spirl_language", "spirl", ("language",), "language", ("L-SPiRL",)),
)}


def baseline(name: str) -> Baseline:
    if name not in BASELINES:
        raise ValueError(f"unknown baseline {name!r} (allowed: {list(BASELINES)})")
    return BASELINES[name]
