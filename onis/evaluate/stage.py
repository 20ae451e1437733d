"""The ``evaluate_<enc>_<modality>`` stages: one-shot imitation of the eval tasks.

Episodes: ``evaluation.tasks`` eval tasks x ``evaluation.K`` x ``evaluation.levels`` x
``evaluation.episodes_per_cell`` episodes per (K, level) cell of the paper's tables, spread
evenly over the tasks (``ceil(episodes_per_cell / tasks)`` per task).  Seeds and dynamics
come from ``evaluation.seed`` (:func:`onis.evaluate.harness.episode_specs`), so every method
meets the same episodes.  Output JSON::

    {"method", "encoder", "modality", "profile", "params": {...},
     "specs": "oneshot" | "unseen_stationary" | "robustness" (SPEC_SETS),
     "episodes": [{task_id, K, level, episode, seed, m, b, completed, score, success, steps
                   [, skill_match]}, ...],
     "summary": [{K, level, episodes, score, ci_low, ci_high, full_completion, mean_steps}, ...],
     "throughput": {env_steps, seconds, env_steps_per_s}}

``skill_match`` (S-OnIS): the skills matching ratio of the episode's demonstration -- the
fraction of its K subtasks whose skill the inferred sequence names at the right position (the
sequence pi_tr is handed; ``tbl: realworld_noisy_finetune``'s "Skills Matching Ratio").
``method`` is "S-OnIS w/ fine-tune" where the S-OnIS checkpoint's prompt was fine-tuned
(``onis finetune-prompt``).
"""
from __future__ import annotations

import logging
import math
import time

from onis.constants import CEILING_MODALITY, METHOD_NAMES, method_name, scene_of, task_set

log = logging.getLogger(__name__)


def _tasks(cfg, seen: bool = False) -> tuple[list, int]:
    """The first ``evaluation.tasks`` eval tasks (``seen``: as many train tasks, round-robin over
    their first subtask, ``TaskSet.seen_tasks``) and the episodes per task of one cell."""
    ts = task_set(cfg)
    n = int(cfg.evaluation.tasks)
    tasks = ts.seen_tasks(n) if seen else list(ts.eval_ids[:n])
    return tasks, max(1, math.ceil(int(cfg.evaluation.episodes_per_cell) / len(tasks)))


def specs_from_config(cfg):
    from .harness import episode_specs

    ev = cfg.evaluation
    tasks, per_task = _tasks(cfg)
    levels = {k: list(v) for k, v in cfg.dynamics.levels.items()}
    return episode_specs(task_ids=tasks, Ks=list(ev.K), levels=list(ev.levels), episodes=per_task,
                         seed=int(ev.seed), m_range=tuple(cfg.dynamics.eval_m), level_b=levels)


def unseen_stationary_specs(cfg):
    """The episodes of the paper's table ``table:language_stationary``, the paper's protocol:
    the SEEN (train) tasks -- ``evaluation.tasks`` of them, round-robin over the first subtask -- in
    stationary dynamics (b = 0) with unseen offsets m ~ U(``evaluation.unseen_m``) (paper: m
    from -0.6 to 0, beyond the train range on the negative side); ``evaluation.K`` x
    ``episodes_per_cell`` episodes per K; seeds from ``evaluation.seed + 1``."""
    from .harness import episode_specs

    ev = cfg.evaluation
    tasks, per_task = _tasks(cfg, seen=True)
    return episode_specs(task_ids=tasks, Ks=list(ev.K), levels=["stationary"], episodes=per_task,
                         seed=int(ev.seed) + 1, m_range=tuple(ev.unseen_m), level_b={"stationary": [0.0, 0.0]})


def robustness_specs(cfg):
    """The episodes of ``fig:dynamics_robustness``: the eval tasks (as Tables 1/2) in stationary
    dynamics (b = 0) with m ~ U(``robustness.m``) (default [-0.6, 0.6]: inside and beyond the
    trained [-0.3, 0.3]); the report bins them by |m| (``robustness.bins``); ``evaluation.K``
    x ``episodes_per_cell`` episodes per K; seeds from ``evaluation.seed + 2``."""
    from .harness import episode_specs

    ev = cfg.evaluation
    tasks, per_task = _tasks(cfg)
    return episode_specs(task_ids=tasks, Ks=list(ev.K), levels=["stationary"], episodes=per_task,
                         seed=int(ev.seed) + 2, m_range=tuple(cfg.robustness.m), level_b={"stationary": [0.0, 0.0]})


# the evaluation episode sets: the name is written into the results JSON ("specs")
SPEC_SETS = {"oneshot": specs_from_config, "unseen_stationary": unseen_stationary_specs,
             "robustness": robustness_specs}


def env_kwargs(cfg) -> dict:
    """The environment's constructor arguments from ``env.*`` (the scene only where it is not the standard one)."""
    kw = {"max_steps_per_subtask": int(cfg.env.max_steps_per_subtask), "w_scale": float(cfg.env.w_scale),
          "jitter": float(cfg.env.jitter)}
    if scene_of(cfg) != "standard":
        kw["scene"] = scene_of(cfg)
    return kw


def evaluate_policy(cfg, policy, specs: str = "oneshot") -> tuple[list, dict]:
    from .harness import evaluate

    specs = SPEC_SETS[specs](cfg)
    t0 = time.time()
    results = evaluate(policy, specs, env_kwargs(cfg), batch=int(cfg.evaluation.batch))
    dt = time.time() - t0
    steps = sum(r.steps for r in results)
    return results, {"env_steps": steps, "seconds": dt, "env_steps_per_s": steps / max(dt, 1e-9)}


def skill_match(agent, demo_of, results) -> list[float]:
    """S-OnIS: per episode, the fraction of its K subtasks that the demonstration's inferred skill
    sequence names at the right position (the skills matching ratio)."""
    names = list(agent.enc.skill_names)
    out = []
    for r in results:
        seq = agent.demo_skills(demo_of(r))   # the sequences the policy was handed (cached)
        true = [names.index(s) for s in r.subtasks]
        out.append(sum(int(a == b) for a, b in zip(seq, true)) / len(true))
    return out


def write_results(out: str, cfg, method: str, modality: str, results, throughput: dict, extra: dict | None = None,
                  specs: str = "oneshot", per_episode: dict | None = None):
    """The results JSON; ``per_episode``: {field: one value per result} added to the episodes' records."""
    from onis.utils.io import atomic_write_json

    from .harness import results_to_records, summarise

    summary = summarise(results)
    records = results_to_records(results)
    for field, values in (per_episode or {}).items():
        for rec, v in zip(records, values, strict=True):
            rec[field] = v
    atomic_write_json(out, {"method": method, "modality": modality, "specs": specs, "profile": cfg.profile,
                            "params": {"evaluation": cfg.get("evaluation"), "env": cfg.get("env"),
                                       "dynamics": cfg.get("dynamics"),
                                       **({"word_knowledge": cfg.get("word_knowledge")} if modality == "language" else {})},
                            "episodes": records, "summary": summary,
                            # wall-clock rates go to the log / MLflow, not into the file (same bytes on rerun)
                            "throughput": {"env_steps": throughput["env_steps"]}, **(extra or {})})
    return summary


def language_rewriter(cfg, modality: str, inputs):
    """What the language evaluations apply to an instruction before the text tower (params
    ``word_knowledge``); None for video."""
    if modality != "language":
        return None
    from onis.clip.word_knowledge import instruction_rewriter

    return instruction_rewriter(cfg.word_knowledge, inputs.backbone)


def run_stage(cfg, encoder: str, modality: str, inputs, out: str, threads: int, rec, specs: str = "oneshot") -> dict:
    from onis.utils.seeding import setup_torch
    from onis.utils.seeding import derive_seed

    from .agent import OnISAgent, eval_demo_source
    from .demos import Demonstrations

    setup_torch(threads, derive_seed(int(cfg.evaluation.seed), "evaluate", encoder, modality))
    agent = OnISAgent.from_inputs(cfg, encoder, inputs)
    demos = Demonstrations(inputs.index, (inputs.emb or {}).get("eval_demos"))
    demo_of = eval_demo_source(demos, modality, cfg.evaluation.instruction_variant, language_rewriter(cfg, modality, inputs))
    policy = agent.policy(demo_of)
    results, thr = evaluate_policy(cfg, policy, specs=specs)
    per_episode = {"skill_match": skill_match(agent, demo_of, results)} if encoder == "s_onis" else None
    demos.close()
    method = method_name(encoder, encoder == "s_onis" and agent.enc.finetuned)
    summary = write_results(out, cfg, method, modality, results, thr, {"encoder": encoder}, specs, per_episode)
    return log_stats(f"evaluate {encoder} {modality} ({specs})", results, summary, thr)


def run_ceiling(cfg, encoder: str, inputs, out: str, threads: int, rec) -> dict:
    """Stage ``evaluate_ceiling_<enc>``: the encoder's pi_tr with the true skills
    (:class:`onis.evaluate.onis_policy.TrueSkillPolicy`) on the Tables 1/2 episodes."""
    from onis.utils.seeding import setup_torch
    from onis.utils.seeding import derive_seed

    from .agent import OnISAgent

    setup_torch(threads, derive_seed(int(cfg.evaluation.seed), "evaluate_ceiling", encoder))
    agent = OnISAgent.from_inputs(cfg, encoder, inputs)
    codes = None
    if encoder == "u_onis":
        from onis.data.index import DatasetIndex
        from onis.skills.evaluate import subtask_codes

        codes = subtask_codes(cfg, inputs.labels["u_onis"], DatasetIndex(inputs.index), agent.H)
        log.info("evaluate_ceiling u_onis: true code per subtask %s", codes)
    results, thr = evaluate_policy(cfg, agent.ceiling_policy(codes))
    extra = {"encoder": encoder, "subtask_codes": codes} if codes else {"encoder": encoder}
    summary = write_results(out, cfg, METHOD_NAMES[encoder], CEILING_MODALITY, results, thr, extra)
    return log_stats(f"evaluate ceiling {encoder}", results, summary, thr)


def log_stats(what: str, results, summary, thr) -> dict:
    stats = {"episodes": len(results), "mean_score": sum(r.score for r in results) / max(1, len(results)), **thr}
    for row in summary:
        stats[f"score_K{row['K']}_{row['level']}"] = row["score"]
    log.info("%s: %s", what, {k: round(v, 3) for k, v in stats.items()})
    return stats
