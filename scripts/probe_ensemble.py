"""Do averaged controllers extrapolate more steadily than one selected checkpoint (issue 12)?
``probe_selection.py`` showed that which checkpoint carries its skills beyond the trained dynamics
is invisible to any in-range validation (held-out K = 4 wanders 0.64-0.98 between checkpoints 500
updates apart).  This probe measures, on the same protocol (Algorithm 1, true S-OnIS skills, quick
settings, trained on |m| <= ``--train-max`` only, held-out train tasks at |m| in ``--test-m``),
three ways of not betting on one checkpoint:

* ``ens_last<N>``: the mean action of the EMA weights at the last N validations (each with its own
  psi_enc and h);
* ``swa_from<S>``: one network whose weights are the uniform average of the validation checkpoints
  from step S on (stochastic weight averaging, Izmailov et al. 2018);
* with ``--combine A.pt B.pt ...`` (checkpoints written by ``--save``): the mean action of the
  selected checkpoints of several training seeds (``ens_seeds``), and of every checkpoint >= S of
  all of them.

No eval task and no eval dynamics are read.

    python scripts/probe_ensemble.py --s-onis results/skills/s_onis.pt \\
        --labels results/skills/labels_s_onis.h5 --index results/data/index.json \\
        --steps 5000 --every 500 --save seed0.pt --json ens_seed0.json
"""
from __future__ import annotations

import argparse
import copy
import json
import os
import sys
import time

import numpy as np


def ensemble_policy(models, skill_set, skill_of):
    """pi_tr given the true skills, acting with the mean of several TransferModels' actions (each
    model embeds the shared history with its own psi_enc)."""
    import torch

    from onis.evaluate.onis_policy import TrueSkillPolicy

    class EnsembleTrueSkillPolicy(TrueSkillPolicy):
        def __init__(self):
            super().__init__(models[0], skill_set, skill_of)
            self.models = list(models)
            for tr in self.models:
                for m in (tr.encoder, tr.policy, tr.decoder):
                    m.eval()

        @torch.no_grad()
        def _actions(self, rows, s, z):
            acts = []
            for tr in self.models:
                self.tr = tr
                out = tr.encoder(torch.as_tensor(self._taus(rows, s)))
                acts.append(tr.policy(torch.as_tensor(tr.norm(s[rows]).astype(np.float32)), z, out.z_q).clamp(-1, 1))
            self.tr = self.models[0]
            a = torch.stack(acts).mean(0).cpu().numpy()
            for j, r in enumerate(rows):
                self.hist_s[r].append(s[r])
                self.hist_a[r].append(a[j])
            return a, np.full(len(rows), -1)

    return EnsembleTrueSkillPolicy()


def weight_average(models):
    """One TransferModel whose floating-point parameters and buffers are the mean of ``models``'."""
    import torch

    out = copy.deepcopy(models[-1])
    with torch.no_grad():
        for name in ("encoder", "decoder", "policy"):
            sds = [getattr(m, name).state_dict() for m in models]
            avg = {k: (torch.stack([sd[k].float() for sd in sds]).mean(0).to(v.dtype) if v.is_floating_point() else v)
                   for k, v in sds[-1].items()}
            getattr(out, name).load_state_dict(avg)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from probe_extrapolation import add_heldout_args, heldout_overrides, heldout_specs, policy_score, train_with_true_skills

    add_heldout_args(ap)
    ap.add_argument("--from-step", type=int, default=1500, help="first checkpoint of the averages")
    ap.add_argument("--save", default=None, help="write the validation checkpoints here (torch.save)")
    ap.add_argument("--combine", nargs="+", default=None, help="evaluate ensembles of these --save files instead")
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    import torch

    from onis.config import load_config
    from onis.dynamics.train import TransferModel, load_model
    from onis.evaluate.selection import rollout_validator, true_skills

    torch.set_num_threads(1)
    over = heldout_overrides(a)
    cfg = load_config(a.params, a.profile, overrides=over)
    skill_set, skill_of = true_skills(cfg, "s_onis", a.labels, a.index)
    held = heldout_specs(a.test_m, a.K, a.episodes)
    t0 = time.time()

    def heldout(models) -> dict:
        pol = ensemble_policy(models, skill_set, skill_of)
        return {f"|m|={m:g} K={K}": policy_score(cfg, pol, specs) for (m, K), specs in held.items()}

    rows = []

    def report(name, models, **extra):
        row = {"name": name, "members": len(models), **extra, **heldout(models), "t": round(time.time() - t0)}
        rows.append(row)
        print(json.dumps(row), flush=True)

    if a.combine:
        runs = [torch.load(p, weights_only=False) for p in a.combine]
        sel = [load_model(r["ckpts"][r["steps"].index(r["selected_step"])]) for r in runs]
        report("ens_seeds_selected", sel, seeds=[r["seed"] for r in runs])
        late = [load_model(c) for r in runs for s, c in zip(r["steps"], r["ckpts"]) if s >= a.from_step]
        report(f"ens_seeds_from{a.from_step}", late)
        report(f"swa_seeds_from{a.from_step}", [weight_average(late)])
    else:
        selector = rollout_validator(cfg, "s_onis", a.labels, a.index)
        ckpts: list[TransferModel] = []
        vals: list[float] = []

        def validate(model: TransferModel) -> float:
            s = selector(model)
            ckpts.append(model)
            vals.append(round(s, 3))
            print(json.dumps({"val": vals[-1], "n": len(ckpts), "t": round(time.time() - t0)}), flush=True)
            return s

        model = train_with_true_skills(cfg, a.s_onis, validate, t0)
        steps = list(model.history["val_step"])
        if a.save:
            torch.save({"seed": cfg.skill_transfer.seed, "steps": steps, "val": vals,
                        "selected_step": model.history.get("selected_step"),
                        "ckpts": [m.state_dict() for m in ckpts]}, a.save)
        for s, v, m in zip(steps, vals, ckpts):
            report(f"step{s}", [m], step=s, val=v, selected=s == model.history.get("selected_step"))
        late = [m for s, m in zip(steps, ckpts) if s >= a.from_step]
        for n in (3, 5):
            if n <= len(late):
                report(f"ens_last{n}", late[-n:])
        report(f"ens_from{a.from_step}", late)
        report(f"swa_from{a.from_step}", [weight_average(late)])
    out = {"train_m": list(cfg.dynamics.train_m), "seed": cfg.skill_transfer.seed, "rows": rows,
           "seconds": round(time.time() - t0)}
    if a.json:
        with open(a.json, "w") as f:
            json.dump(out, f, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
