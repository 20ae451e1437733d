"""Which collection noise lets pi_tr carry out its skills BEYOND the trained dynamics (issue 12),
chosen without the eval dynamics: train Algorithm 1 (true S-OnIS skills, quick settings) on the
configs with |m| <= ``--train-max`` only, select by rollouts in that range, then roll out on the
TRAIN tasks (validation seeds, b = 0) at fixed m inside the range and beyond it (the held-out
train configs).  The real protocol trains on |m| <= 0.3 and tests on |m| <= 0.45; holding out
|m| in (0.2, 0.3] reproduces that extrapolation gap inside the training dynamics.

    python scripts/probe_extrapolation.py --s-onis results/skills/s_onis.pt \\
        --labels results/skills/labels_s_onis.h5 --index results/data/index.json \\
        --variant 0.1:0 --variant 0.1:0.9
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np


def reduced_range(base, train_max: float) -> dict:
    """Overrides that train on the configs with |m| <= ``train_max`` only."""
    train_m = [m for m in base.dynamics.train_m if abs(m) <= train_max + 1e-9]
    return {"dynamics.train_m": train_m, "data.config_ids": list(range(len(train_m)))}


def add_heldout_args(ap) -> None:
    """The arguments shared by the held-out-dynamics probes of pi_tr's training (probe_selection.py,
    probe_ensemble.py): artifacts, the reduced training range, the held-out |m|, training length."""
    ap.add_argument("--profile", default="quick")
    ap.add_argument("--params", default="params.yaml")
    ap.add_argument("--s-onis", required=True)
    ap.add_argument("--labels", required=True)
    ap.add_argument("--index", required=True)
    ap.add_argument("--train-max", type=float, default=0.2)
    ap.add_argument("--test-m", type=float, nargs="+", default=[0.3])
    ap.add_argument("--episodes", type=int, default=32, help="held-out episodes per (|m|, K), alternating sign")
    ap.add_argument("--K", type=int, nargs="+", default=[1, 4])
    ap.add_argument("--steps", type=int, default=5000)
    ap.add_argument("--every", type=int, default=500)
    ap.add_argument("--seed", type=int, default=None, help="skill_transfer.seed (default: the params')")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="further params overrides (YAML values), e.g. dynamics_encoder.vq=false")


def heldout_overrides(a) -> dict:
    """The params overrides of :func:`add_heldout_args`' arguments."""
    import yaml

    from onis.config import load_config

    over = {**reduced_range(load_config(a.params, a.profile), a.train_max),
            "skill_transfer.steps": a.steps, "skill_transfer.selection.every": a.every}
    if a.seed is not None:
        over["skill_transfer.seed"] = a.seed
    for kv in a.set:
        key, _, value = kv.partition("=")
        over[key] = yaml.safe_load(value)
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


def train_with_true_skills(cfg, s_onis_path: str, validate, t0: float):
    """Algorithm 1 on the params' train episodes (collected in memory, the params' collection noise),
    every step given the true subtask's z_L of the S-OnIS checkpoint; ``validate`` as in
    :func:`onis.dynamics.train.train_transfer`."""
    import time

    from probe_dart_bc import episodes

    from onis.dynamics.train import TransferConfig, train_transfer
    from onis.skills.s_onis import SOnIS
    from onis.utils.seeding import derive_seed

    enc = SOnIS.load(s_onis_path)
    eps = episodes(cfg, cfg.data.expert_noise, enc.z_L.astype(np.float32), list(enc.skill_names),
                   rho=cfg.data.expert_noise_rho)
    print(f"data: {len(eps)} episodes in {time.time() - t0:.0f} s", flush=True)
    tc = TransferConfig.from_config(cfg, seed=derive_seed(cfg.skill_transfer.seed, "train_transfer", "s_onis"))
    return train_transfer(eps, tc, progress=False, validate=validate)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--profile", default="quick")
    ap.add_argument("--params", default="params.yaml")
    ap.add_argument("--variant", action="append", required=True, help="SIGMA:RHO[:clean] of data.expert_noise(_rho); "
                    "':clean' gives psi_enc the recorded instead of the executed actions")
    ap.add_argument("--s-onis", required=True)
    ap.add_argument("--labels", required=True)
    ap.add_argument("--index", required=True)
    ap.add_argument("--train-max", type=float, default=0.2)
    ap.add_argument("--test-m", type=float, nargs="+", default=[0.0, 0.25, 0.3])
    ap.add_argument("--episodes", type=int, default=32, help="per (m, sign, K)")
    ap.add_argument("--K", type=int, nargs="+", default=[1, 4])
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    import torch

    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from probe_dart_bc import episodes

    from onis.config import load_config
    from onis.dynamics.train import TransferConfig, train_transfer
    from onis.evaluate.selection import rollout_validator, true_skills
    from onis.skills.s_onis import SOnIS
    from onis.utils.seeding import derive_seed

    torch.set_num_threads(1)
    cfg = load_config(a.params, a.profile, overrides=reduced_range(load_config(a.params, a.profile), a.train_max))
    train_m = list(cfg.dynamics.train_m)
    enc = SOnIS.load(a.s_onis)
    validate = rollout_validator(cfg, "s_onis", a.labels, a.index)   # selection inside the reduced range
    skill_set, skill_of = true_skills(cfg, "s_onis", a.labels, a.index)
    rows = []
    for v in a.variant:
        parts = v.split(":")
        sigma, rho, clean = float(parts[0]), float(parts[1]), parts[2:] == ["clean"]
        t0 = time.time()
        eps = episodes(cfg, sigma, enc.z_L.astype(np.float32), list(enc.skill_names), rho=rho)
        if clean:
            for e in eps:
                e.executed = None
        tc = TransferConfig.from_config(cfg, seed=derive_seed(cfg.skill_transfer.seed, "train_transfer", "s_onis"))
        model = train_transfer(eps, tc, progress=False, validate=validate)
        row = {"sigma": sigma, "rho": rho, "tau_actions": "recorded" if clean else "executed", "train_m": train_m, "val_step": model.history["val_step"],
               "val_score": model.history["val_score"], "train_s": round(time.time() - t0)}
        for (m, K), specs in heldout_specs(a.test_m, a.K, a.episodes).items():
            row[f"|m|={m:g} K={K}"] = true_skill_score(cfg, model, skill_set, skill_of, specs)
        rows.append(row)
        print(json.dumps(row), flush=True)
    if a.json:
        with open(a.json, "w") as f:
            json.dump(rows, f, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
