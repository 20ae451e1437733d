"""The registry of the paper's baselines: the families (:data:`FAMILIES`, one line each: the
class, a :class:`onis.baselines.family.BaselineFamily`, that builds, trains, loads and runs
its models, with its params section ``baselines.<family>``) and the trained models of the
paper's columns (:data:`BASELINES`, one entry each; ``spec`` in the family's methods: what
the model is conditioned on).  Names only at import (no torch): the pipeline reads it to
build its stages.

Adding a family: its module (a ``BaselineFamily`` subclass), its line in ``FAMILIES``, its
params section (``onis.params.Baselines`` and params.yaml) and its models in ``BASELINES``.
"""
from __future__ import annotations

import importlib
from dataclasses import dataclass

__all__ = ["Baseline", "BASELINES", "FAMILIES", "UNSEEN_BASELINES", "baseline", "family"]

# family name (= params section baselines.<name>, checkpoint kind) -> "module:class"
FAMILIES: dict[str, str] = {
    "bcz": "onis.baselines.bcz:BCZFamily",
    "dt": "onis.baselines.dt:DTFamily",
    "spirl": "onis.baselines.spirl:SPiRLFamily",
}


def family(name: str):
    """The family's :class:`onis.baselines.family.BaselineFamily` (imports torch)."""
    if name not in FAMILIES:
        raise ValueError(f"unknown baseline family {name!r} (allowed: {list(FAMILIES)})")
    mod, cls = FAMILIES[name].split(":")
    return getattr(importlib.import_module(mod), cls)()


@dataclass(frozen=True)
class Baseline:
    name: str               # checkpoint results/baselines/<name>.pt
    family: str             # a key of FAMILIES: bcz | dt | spirl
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
    def impl(self):
        """The family's :class:`onis.baselines.family.BaselineFamily` (imports torch)."""
        return family(self.family)


BASELINES: dict[str, Baseline] = {b.name: b for b in (
    Baseline("bcz", "bcz", ("video", "language"), None, ("BC-Z", "BC-Z")),
    Baseline("dt_video", "dt", ("video",), "video", ("V-DT",)),
    Baseline("dt_language", "dt", ("language",), "language", ("L-DT",)),
    Baseline("mgdt_language", "dt", ("language",), "language", ("Multi-DT",), multigame=True),
    Baseline("spirl_video", "spirl", ("video",), "video", ("V-SPiRL",)),
    Baseline("spirl_language", "spirl", ("language",), "language", ("L-SPiRL",)),
)}
# the baselines of table:language_stationary (the paper's columns there)
UNSEEN_BASELINES: tuple[str, ...] = ("bcz", "dt_language", "spirl_language")


def baseline(name: str) -> Baseline:
    if name not in BASELINES:
        raise ValueError(f"unknown baseline {name!r} (allowed: {list(BASELINES)})")
    return BASELINES[name]
