"""Variants as data: a variant is a name plus params overrides (and the stages whose
results it wants); :func:`onis.pipeline.expand_variants` turns each into stages.

A variant's stages are copies of the main stages that its overrides reach: every stage
that reads an overridden key (its ``params``), and every stage downstream of one, up to
the variant's ``targets``.  Every other input is the main run's artifact (reused, never
recomputed).  A copy is named ``<stage>__<variant>``, writes under the variant's ``root``
(same layout as ``results/``) and passes the overrides to its command as
``--set KEY=VALUE`` (validated like params.yaml, part of the params hash, an MLflow tag).
Snakemake and DVC get the same copies.

Adding a variant is one entry in :data:`VARIANTS` below, e.g.::

    Variant("no_vq", {"dynamics_encoder.vq": False}, targets=ONIS_EVALS, group="ablations")

``group`` is the aggregate target the variant's results join (``ablations``, ``seeds``);
``profiles`` limits where it is expanded (e.g. not in the CI's ``tiny`` run).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping

from onis.constants import ENCODERS, MODALITIES

# the training seeds of the headline chain (domain CLIP -> skills -> transfer)
SEED_KEYS: tuple[str, ...] = ("clip.domain.seed", "skills.seed", "skill_transfer.seed")
# the OnIS one-shot evaluation stages (Tables 1/2)
ONIS_EVALS: tuple[str, ...] = tuple(f"evaluate_{e}_{m}" for e in ENCODERS for m in MODALITIES)


@dataclass(frozen=True)
class Variant:
    name: str
    overrides: Mapping[str, Any]
    targets: tuple[str, ...] = ()            # main stages whose variant results are wanted (() = all reached)
    group: str = "ablations"                 # aggregate stage the results join
    root: str | None = None                  # output root (default results/variants/<name>)
    profiles: tuple[str, ...] | None = None  # profiles it is expanded in (None: every profile)
    doc: str = ""
    sets: tuple[str, ...] = field(init=False, default=())

    def __post_init__(self):
        if not self.name.isidentifier() or "__" in self.name:
            raise ValueError(f"variant {self.name!r}: the name must be an identifier without '__'")
        if not self.overrides:
            raise ValueError(f"variant {self.name}: no overrides")
        object.__setattr__(self, "sets", tuple(f"{k}={_yaml_value(v)}" for k, v in self.overrides.items()))

    @property
    def out_root(self) -> str:
        return self.root or f"results/variants/{self.name}"

    def in_profile(self, profile: str) -> bool:
        return self.profiles is None or profile in self.profiles


def _yaml_value(v: Any) -> str:
    """The override's value as ``--set`` parses it (YAML)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float, str)):
        return str(v)
    import json

    return json.dumps(v)


def seed_variant(seed: int) -> Variant:
    """A training-seed replicate of the headline chain, paired with the main run (same
    evaluation episodes); its results feed the report's "Seed spread" table."""
    return Variant(f"seed{seed}", {k: int(seed) for k in SEED_KEYS}, targets=ONIS_EVALS, group="seeds",
                   root=f"results/seeds/seed{seed}", profiles=("quick", "paper"),
                   doc=f"training seed {seed} of domain CLIP, skills and skill transfer")


# --------------------------------------------------------------------------- the table
VARIANTS: tuple[Variant, ...] = (
    # training-seed replicates of Tables 1/2 (the main run is seed 0); each ~48 min on quick
    # with 2 cores (measured 2026-12-16)
    seed_variant(1),
    seed_variant(2),
)
