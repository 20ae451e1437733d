"""The held-out-dynamics protocol of pi_tr's training studies (collection_noise.py,
selection_vs_heldout_dynamics.py, averaging_vs_continuous_h.py), chosen without the eval dynamics:

* Algorithm 1 trains on the train episodes of the configs with |m| <= ``--train-max`` only,
  collected in memory (no frames) by the expert with the params' collection noise, every step
  given the TRUE current subtask's skill (the z_L of an S-OnIS checkpoint: the skills are out
  of the picture);
* model selection (``skill_transfer.selection``) rolls out in that reduced range;
* the held-out score: pi_tr with the true skills on the TRAIN tasks at fixed m = +-|m| for |m|
  in ``--test-m`` (b = 0, own seeds; alternating sign).

The real protocol trains on |m| <= 0.3 and is scored up to |m| = 0.45; holding out |m| in
(0.2, 0.3] reproduces that extrapolation gap inside the training dynamics.  No eval task and no
eval dynamics are read.
"""
from __future__ import annotations

import time

import numpy as np


def reduced_range(base, train_max: float) -> dict:
    """Overrides that train on the configs with |m| <= ``train_max`` only."""
    train_m = [m for m in base.dynamics.train_m if abs(m) <= train_max + 1e-9]
    return {"dynamics.train_m": train_m, "data.config_ids": list(range(len(train_m)))}


def add_heldout_args(ap, test_m=(0.3,), steps: int | None = 5000, every: int | None = 500) -> None:
    """The protocol's arguments: artifacts, the reduced range, the held-out |m|, training length."""
    ap.add_argument("--s-onis", default="results/skills/s_onis.pt", help="its z_L are the true skills")
    ap.add_argument("--labels", default="results/skills/labels_s_onis.h5", help="S-OnIS labels (their skill set)")
    ap.add_argument("--index", default="results/data/index.json")
    ap.add_argument("--train-max", type=float, default=0.2, help="train on the configs with |m| <= this")
    ap.add_argument("--test-m", type=float, nargs="+", default=list(test_m), help="held-out |m| (both signs)")
    ap.add_argument("--episodes", type=int, default=32, help="held-out episodes per (|m|, K), alternating sign")
    ap.add_argument("--K", type=int, nargs="+", default=[1, 4])
    ap.add_argument("--steps", type=int, default=steps, help="skill_transfer.steps (default: %(default)s; "
                    "None: the profile's)")
    ap.add_argument("--every", type=int, default=every, help="skill_transfer.selection.every (None: the profile's)")
    ap.add_argument("--seed", type=int, default=None, help="skill_transfer.seed (default: the params')")


def heldout_overrides(a) -> dict:
    """The params overrides of :func:`add_heldout_args`' arguments (``--set`` is applied after them)."""
    from onis.config import load_config

    over = reduced_range(load_config(a.params, a.profile), a.train_max)
    if a.steps is not None:
        over["skill_transfer.steps"] = a.steps
    if a.every is not None:
        over["skill_transfer.selection.every"] = a.every
    if a.seed is not None:
        over["skill_transfer.seed"] = a.seed
    return over


def heldout_specs(test_m, Ks, episodes: int, seed: int = 2024) -> dict:
    """{(|m|, K): episode specs}: the train tasks at fixed m = +-|m| (alternating sign), b = 0."""
    from onis.constants import TRAIN_TASK_IDS
    from onis.evaluate.harness import EpisodeSpec

    rng = np.random.default_rng(seed)
    return {(m, K): [EpisodeSpec(TRAIN_TASK_IDS[e % len(TRAIN_TASK_IDS)], K, "stationary", e,
                                 int(rng.integers(2**31 - 1)), (1 if e % 2 else -1) * m, 0.0)
                     for e in range(episodes)] for m in test_m for K in Ks}


def policy_score(cfg, policy, specs) -> float:
    """Mean score (subtasks completed in order / K) of ``policy`` on ``specs``."""
    from onis.evaluate.harness import evaluate
    from onis.evaluate.stage import env_kwargs

    res = evaluate(policy, specs, env_kwargs(cfg), batch=cfg.evaluation.batch, progress=False)
    return round(float(np.mean([r.score for r in res])), 3)


def true_skill_score(cfg, model, skill_set, skill_of, specs) -> float:
    """:func:`policy_score` of pi_tr given the true skills."""
    from onis.evaluate.onis_policy import TrueSkillPolicy

    return policy_score(cfg, TrueSkillPolicy(model, skill_set, skill_of), specs)


def true_skill_episodes(cfg, sigma: float, rho: float, z_L: np.ndarray, names: list):
    """The params' train episodes (every config of ``data.config_ids``, ``data.episodes_per_task``
    per train task, the datasets' seeds), collected in memory without frames with collection
    noise (``sigma``, ``rho``), each step labelled with the true current subtask's row of ``z_L``."""
    import onis.envs as api
    from onis.data import generate
    from onis.dynamics.train import Episode

    dyn, tasks, out = generate.train_dynamics(cfg), generate.task_list(cfg), []
    for c in generate.config_ids(cfg):
        for tid in generate.train_task_ids(cfg):
            for e in range(cfg.data.episodes_per_task):
                seed = generate.derive_seed(cfg.data.seed, "train", c, tid, e)
                env = generate.make_env(api, cfg, tasks[tid], dyn[c], seed)
                rec = generate.run_episode(env, api.Expert, seed, 1, render=False, noise=sigma, noise_rho=rho)
                env.close()
                g = np.array([names.index(s) for s in tasks[tid]])[rec.subtask_ids.astype(np.int64)]
                out.append(Episode(rec.states.astype(np.float32), rec.actions.astype(np.float32), z_L[g],
                                   rec.executed.astype(np.float32)))
    return out


def train_with_true_skills(cfg, s_onis_path: str, validate, sigma: float | None = None, rho: float | None = None,
                           recorded_actions: bool = False):
    """Algorithm 1 on :func:`true_skill_episodes` (collection noise: the params' unless given);
    ``recorded_actions``: psi_enc reads the recorded instead of the executed actions;
    ``validate`` as in :func:`onis.dynamics.train.train_transfer`."""
    import torch

    from onis.dynamics.train import TransferConfig, train_transfer
    from onis.skills.s_onis import SOnIS
    from onis.utils.seeding import derive_seed, setup_torch

    t0 = time.time()
    enc = SOnIS.load(s_onis_path)
    sigma = cfg.data.expert_noise if sigma is None else sigma
    rho = cfg.data.expert_noise_rho if rho is None else rho
    eps = true_skill_episodes(cfg, sigma, rho, enc.z_L.astype(np.float32), list(enc.skill_names))
    if recorded_actions:
        for e in eps:
            e.executed = None
    print(f"data: {len(eps)} episodes, {sum(len(e.states) for e in eps)} steps in {time.time() - t0:.0f} s", flush=True)
    seed = derive_seed(cfg.skill_transfer.seed, "train_transfer", "s_onis")
    setup_torch(torch.get_num_threads(), seed)   # as the stage (onis.dynamics.stage): deterministic kernels, seeded
    return train_transfer(eps, TransferConfig.from_config(cfg, seed=seed), progress=False, validate=validate)
