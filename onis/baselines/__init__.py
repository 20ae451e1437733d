"""The paper's baselines (Sec. 4.2, App. B.2): BC-Z, DT (V-DT, L-DT), Multi-game DT
(Multi-DT), SPiRL (V-SPiRL, L-SPiRL).  Same training data and CLIP backbone as OnIS,
evaluated by the same harness (:mod:`onis.evaluate.harness`) through
:class:`onis.baselines.common.BaselinePolicy`.

A *variant* is one trained model: ``bcz`` (both modalities: BC-Z's language regression
network serves video), ``dt_<mod>``, ``mgdt_language``, ``spirl_<mod>``.
"""
from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Variant", "VARIANTS", "variant"]


@dataclass(frozen=True)
class Variant:
    name: str               # checkpoint results/baselines/<name>.pt
    family: str             # module: bcz | dt | spirl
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


VARIANTS: dict[str, Variant] = {v.name: v for v in (
    Variant("bcz", "bcz", ("video", "language"), None, ("BC-Z", "BC-Z")),
    Variant("dt_video", "dt", ("video",), "video", ("V-DT",)),
    Variant("dt_language", "dt", ("language",), "language", ("L-DT",)),
    Variant("mgdt_language", "dt", ("language",), "language", ("Multi-DT",), multigame=True),
    Variant("spirl_video", "spirl", ("video",), "video", ("V-SPiRL",)),
    Variant("spirl_language", "spirl", ("language",), "language", ("L-SPiRL",)),
)}


def variant(name: str) -> Variant:
    if name not in VARIANTS:
        raise ValueError(f"unknown baseline {name!r} (allowed: {list(VARIANTS)})")
    return VARIANTS[name]
