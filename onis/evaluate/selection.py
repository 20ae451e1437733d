"""Model selection of Algorithm 1 by closed-loop rollouts on the VALIDATION split: the TRAIN
tasks (the first ``evaluation.tasks`` of ``TRAIN_TASK_IDS``), their own seeds
(``evaluation.seed + 2``), the training dynamics (b = 0, m ~ U[min, max] of
``dynamics.train_m``) -- never the eval tasks or the eval dynamics.  The rollouts run pi_tr
with the true skills (:class:`~onis.evaluate.onis_policy.TrueSkillPolicy`): the controller is
selected for carrying out the skills it is given, which is what ``train_transfer`` trains.

``skill_transfer.selection``: ``every`` steps (0: off, the final weights are deployed),
``episodes`` per K, the ``K`` values.  :func:`rollout_validator` returns the callable
``train_transfer`` calls with a snapshot of the deployable model (the EMA weights).  The
baselines are selected the same way (``baselines.selection``, :mod:`onis.baselines.stage`):
their own policy, given one demonstration of the validation task -- the instruction, or the
video of a validation demonstration (``val_demos``, :class:`~onis.evaluate.demos.Demonstrations`).
"""
from __future__ import annotations

import json
import math

from onis.constants import TRAIN_TASK_IDS


def validation_specs(cfg, sel=None):
    """The validation episodes; ``sel`` a ``RolloutSelection`` section (default
    ``skill_transfer.selection``; the baselines pass ``baselines.selection``)."""
    from .harness import episode_specs

    sel = cfg.skill_transfer.selection if sel is None else sel
    tasks = list(TRAIN_TASK_IDS[: cfg.evaluation.tasks])
    m = cfg.dynamics.train_m
    return episode_specs(task_ids=tasks, Ks=list(sel.K), levels=["stationary"],
                         episodes=max(1, math.ceil(sel.episodes / len(tasks))), seed=cfg.evaluation.seed + 2,
                         m_range=(min(m), max(m)), level_b={"stationary": [0.0, 0.0]})


def true_skills(cfg, encoder: str, labels_path: str, index_path: str):
    """(skill_set, {subtask: row}) of the encoder's labels: S-OnIS its z_L by skill name,
    U-OnIS the codebook with each subtask's majority code (:func:`onis.skills.evaluate.subtask_codes`)."""
    from onis.skills.labels import read_labels

    _, skill_set, attrs = read_labels(labels_path)
    if encoder == "s_onis":
        return skill_set, {n: i for i, n in enumerate(json.loads(attrs["skill_names"]))}
    from onis.data.index import DatasetIndex
    from onis.skills.evaluate import subtask_codes

    return skill_set, subtask_codes(cfg, labels_path, DatasetIndex(index_path), 1)


def rollout_validator(cfg, encoder: str, labels_path: str, index_path: str):
    """``validate(model) -> mean score`` (subtasks completed in order / K) on the validation specs."""
    from .harness import evaluate
    from .onis_policy import TrueSkillPolicy
    from .stage import env_kwargs

    skill_set, skill_of = true_skills(cfg, encoder, labels_path, index_path)
    specs = validation_specs(cfg)

    def validate(model) -> float:
        res = evaluate(TrueSkillPolicy(model, skill_set, skill_of), specs, env_kwargs(cfg),
                       batch=cfg.evaluation.batch, progress=False)
        return float(sum(r.score for r in res) / len(res))

    return validate
