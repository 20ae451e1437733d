"""The paper's baselines (Sec. 4.2, App. B.2): BC-Z, DT (V-DT, L-DT), Multi-game DT
(Multi-DT), SPiRL (V-SPiRL, L-SPiRL).  Same training data and CLIP backbone as OnIS,
evaluated by the same harness (:mod:`onis.evaluate.harness`) through
:class:`onis.baselines.common.BaselinePolicy`.

A *baseline* is one trained model (:data:`onis.baselines.registry.BASELINES`): ``bcz``
(both modalities: BC-Z's language regression network serves video), ``dt_<mod>``,
``mgdt_language``, ``spirl_<mod>``.
"""
from __future__ import annotations

from .registry import BASELINES, Baseline, baseline

__all__ = ["Baseline", "BASELINES", "baseline"]
