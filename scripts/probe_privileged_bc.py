"""Is the expert learnable by a Markov policy? (issue 12, item 2.)  A privileged BC -- pi_tr's
MLP (``skill_transfer.n_layers`` x ``hidden``) on the state, the TRUE current subtask (one-hot)
and, with ``--with-w``, the TRUE w_t that the next step adds -- trained on the train datasets and
rolled out on the validation split (TRAIN tasks, own seeds, training dynamics) with the true
subtask and w_t at every step.  If it cannot reach ~97% at K = 1, the data or the expert (not the
skills, not psi_enc) are the problem.

    python scripts/probe_privileged_bc.py --profile quick --steps 4000 [--with-w] [--K 1 4] [--episodes 16]

Extrapolation (the held-out-dynamics protocol of ``probe_extrapolation.py``): ``--train-max 0.2`` trains on
the episodes with |m| <= 0.2 only, ``--test-m 0.3`` also rolls out on the train tasks at the held-out
m = +-0.3 -- does an MLP that is TOLD w_t carry its skills beyond the trained w?
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np
import torch


def load_train(index_path: str, names: list[str], train_max: float | None = None):
    from onis.data.index import DatasetIndex

    S, A, Z, W = [], [], [], []
    for ep in DatasetIndex(index_path):
        d = ep.load(["states", "actions", "subtask_ids", "w"])
        if train_max is not None and abs(float(d["w"][0])) > train_max + 1e-9:   # b = 0: w_t = m
            continue
        g = np.array([names.index(s) for s in ep.subtasks])[d["subtask_ids"].astype(np.int64)]
        S.append(d["states"].astype(np.float32)), A.append(d["actions"].astype(np.float32))
        Z.append(np.eye(len(names), dtype=np.float32)[g]), W.append(d["w"].astype(np.float32)[:, None])
    return (np.concatenate(x) for x in (S, A, Z, W))


class PrivilegedPolicy:
    """The harness interface: a_t = MLP(norm(s_t), onehot(true subtask), [w_t])."""

    def __init__(self, net, mean, std, names, with_w):
        self.net, self.mean, self.std, self.names, self.with_w = net.eval(), mean, std, names, with_w

    def reset(self, envs, specs):
        self.subtasks = [tuple(e.subtasks) for e in envs]

    @torch.no_grad()
    def act(self, obs, infos, alive):
        s = (np.asarray(obs, np.float32) - self.mean) / self.std
        z = np.zeros((len(obs), len(self.names)), np.float32)
        for r, info in enumerate(infos):
            t = self.subtasks[r]
            z[r, self.names.index(t[min(int(info["stage"]), len(t) - 1)])] = 1.0
        x = [s, z] + ([np.array([[float(i["w"])] for i in infos], np.float32)] if self.with_w else [])
        return self.net(torch.from_numpy(np.concatenate(x, 1))).clamp(-1, 1).numpy()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--profile", default="quick")
    ap.add_argument("--params", default="params.yaml")
    ap.add_argument("--index", default="results/data/index.json")
    ap.add_argument("--steps", type=int, default=4000)
    ap.add_argument("--batch", type=int, default=512)
    ap.add_argument("--lr", type=float, default=1e-3)
    ap.add_argument("--with-w", action="store_true", help="give the policy the true w_t too")
    ap.add_argument("--K", type=int, nargs="+", default=[1, 4])
    ap.add_argument("--episodes", type=int, default=16, help="validation episodes per K")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--train-max", type=float, default=None, help="train on the episodes with |m| <= this only")
    ap.add_argument("--test-m", type=float, nargs="*", default=[], help="held-out |m| (train tasks, both signs)")
    ap.add_argument("--heldout-episodes", type=int, default=32)
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    torch.manual_seed(a.seed)
    rng = np.random.default_rng(a.seed)

    from onis.config import load_config
    from onis.evaluate.harness import evaluate, summarise
    from onis.evaluate.selection import validation_specs
    from onis.evaluate.stage import env_kwargs
    from onis.nn import MLP

    over = {"skill_transfer.selection.K": a.K, "skill_transfer.selection.episodes": a.episodes}
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from probe_extrapolation import heldout_specs, policy_score, reduced_range

    if a.train_max is not None:   # validation in the reduced range too
        over.update(reduced_range(load_config(a.params, a.profile), a.train_max))
    cfg = load_config(a.params, a.profile, overrides=over)
    names = list(cfg.env.subtasks)
    S, A, Z, W = load_train(a.index, names, a.train_max)
    mean, std = S.mean(0), S.std(0)
    std[std < 1e-3] = 1.0
    X = np.concatenate([(S - mean) / std, Z] + ([W] if a.with_w else []), 1).astype(np.float32)
    st = cfg.skill_transfer
    net = MLP(X.shape[1], 4, hidden=st.hidden, n_layers=st.n_layers, activation=st.activation)
    opt = torch.optim.Adam(net.parameters(), lr=a.lr)
    Xt, At = torch.from_numpy(X), torch.from_numpy(A)
    t0, losses = time.time(), []
    for step in range(a.steps):
        i = torch.from_numpy(rng.integers(0, len(X), a.batch))
        loss = torch.nn.functional.mse_loss(net(Xt[i]), At[i])
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(float(loss.detach()))
    train_s = time.time() - t0
    policy = PrivilegedPolicy(net, mean, std, names, a.with_w)
    res = evaluate(policy, validation_specs(cfg), env_kwargs(cfg), batch=cfg.evaluation.batch, progress=False)
    heldout = {}
    if a.test_m:   # the held-out |m|
        for (m, K), specs in heldout_specs(a.test_m, a.K, a.heldout_episodes).items():
            heldout[f"|m|={m:g} K={K}"] = policy_score(cfg, policy, specs)
    out = {"with_w": a.with_w, "steps": a.steps, "train_steps_of_data": int(len(X)), "train_seconds": round(train_s, 1),
           "loss_first": float(np.mean(losses[:50])), "loss_last": float(np.mean(losses[-50:])),
           "validation": [{k: r[k] for k in ("K", "level", "episodes", "score", "full_completion")}
                          for r in summarise(res)], "train_max": a.train_max, "heldout": heldout}
    print(json.dumps(out, indent=1))
    if a.json:
        with open(a.json, "w") as f:
            json.dump(out, f, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
