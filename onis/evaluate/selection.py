"""Model selection of Algorithm 1 by closed-loop rollouts on the VALIDATION split: the TRAIN
tasks (``evaluation.tasks`` of the scene's train tasks taken round-robin over their first subtask,
``onis.constants.TaskSet.seen_tasks``, so every first subtask is asked for), their own seeds
(``evaluation.seed + 2``), the training dynamics (b = 0, m ~ U[min, max] of
``dynamics.train_m``) -- never the eval tasks or the eval dynamics.  The rollouts run pi_tr
with the true skills (:class:`~onis.evaluate.onis_policy.TrueSkillPolicy`): the controller is
selected for carrying out the skills it is given, which is what ``train_transfer`` trains.
S-OnIS's true skill is the current subtask's z_L.  U-OnIS's skills are codes of (instruction,
last H states), so its true skills are what labelled its training data: the codes its
language encoder theta_l gives at every step for the validation task's own instruction
(:class:`~onis.evaluate.onis_policy.UOnISPolicy` on the language path; the instruction texts of
the U-OnIS checkpoint) at the steps its labels take them (``skills.u_onis.hold``; ``reward``: where
the environment rewards a subtask, as in the labels).  A fixed code per subtask is not what its
pi_tr was trained on.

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

from onis.constants import task_set


def validation_specs(cfg, sel=None, tasks=None):
    """The validation episodes; ``sel`` a ``RolloutSelection`` section (default
    ``skill_transfer.selection``; the baselines pass ``baselines.selection``); ``tasks``: other
    TRAIN task ids than the split's (a study's; never eval tasks)."""
    from .harness import episode_specs

    sel = cfg.skill_transfer.selection if sel is None else sel
    ts = task_set(cfg)
    if tasks is not None and not set(tasks) <= set(ts.train_ids):
        raise ValueError(f"validation tasks {sorted(set(tasks) - set(ts.train_ids))} are not train tasks")
    tasks = ts.seen_tasks(cfg.evaluation.tasks) if tasks is None else list(tasks)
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


def validation_policy(cfg, encoder: str, labels_path: str, index_path: str, u_onis: str | None = None,
                      backbone: str | None = None):
    """``make(transfer_model) -> BatchPolicy`` with the encoder's true skills (module docstring);
    U-OnIS needs its model and, for instructions its checkpoint does not hold, the backbone."""
    from .onis_policy import TrueSkillPolicy, UOnISPolicy

    if encoder == "u_onis":
        from onis.clip.text import TextEmbedder
        from onis.data.instructions import episode_instruction
        from onis.skills import u_onis as umod
        from onis.utils.errors import need

        model, ck = umod.load(need(u_onis, "U-OnIS encoder (its language path selects U-OnIS's pi_tr)"))
        text = TextEmbedder(backbone, umod.instruction_texts(ck))

        def context(sp):
            return "language", model.context(episode_instruction(sp.subtasks), text)

        return lambda tr: UOnISPolicy(tr, model, context, env_rewards=True)
    skill_set, skill_of = true_skills(cfg, encoder, labels_path, index_path)
    return lambda tr: TrueSkillPolicy(tr, skill_set, skill_of)


def rollout_validator(cfg, encoder: str, labels_path: str, index_path: str, u_onis: str | None = None,
                      backbone: str | None = None):
    """``validate(model) -> mean score`` (subtasks completed in order / K) on the validation specs."""
    from .harness import EnvPool, evaluate
    from .stage import env_kwargs

    make = validation_policy(cfg, encoder, labels_path, index_path, u_onis, backbone)
    specs = validation_specs(cfg)
    pool = EnvPool(env_kwargs(cfg))   # the validation's environments, built once

    def validate(model) -> float:
        res = evaluate(make(model), specs, env_kwargs(cfg), batch=cfg.evaluation.batch, progress=False, pool=pool)
        return float(sum(r.score for r in res) / len(res))

    return validate
