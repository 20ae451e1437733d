"""Do averaged controllers, or a continuous dynamics embedding h, extrapolate more steadily than
one selected checkpoint?  selection_vs_heldout_dynamics.py shows that which checkpoint carries its
skills beyond the trained dynamics is invisible to any in-range validation.  On the same held-out
protocol (experiments/_heldout.py: Algorithm 1, true S-OnIS skills, trained on |m| <= ``--train-max``,
held-out train tasks at |m| in ``--test-m``) this scores every validation checkpoint and three ways
of not betting on one of them:

* ``ens_last<N>``: the mean action of the EMA weights at the last N validations (each with its own
  psi_enc and h);
* ``ens_from<S>`` / ``swa_from<S>``: the mean action of, or one network whose weights are the uniform
  average of (stochastic weight averaging, Izmailov et al. 2018), the checkpoints from step S on;
* with ``--combine A.pt B.pt ...`` (checkpoints written by ``--save``): the mean action of the
  selected checkpoints of several training seeds, and of every checkpoint >= S of all of them.

The encoder is the params' (``dynamics_encoder.vq: false``, h continuous); ``--set
dynamics_encoder.vq=true`` gives the paper's quantized h.  No eval task and no eval dynamics are read.

    python experiments/averaging_vs_continuous_h.py --profile quick --steps 5000 --every 500 --seed 0 \\
        [--set dynamics_encoder.vq=true] [--save seed0.pt] --out results/experiments/averaging_vs_continuous_h.json
"""
from __future__ import annotations

import copy
import json
import time

import numpy as np

from _common import load_cfg, parse, parser, write_result
from _heldout import add_heldout_args, heldout_overrides, heldout_specs, policy_score, train_with_true_skills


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
            self._record(rows, s, a)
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
    ap = parser(__doc__, "averaging_vs_continuous_h")
    add_heldout_args(ap)
    ap.add_argument("--from-step", type=int, default=1500, help="first checkpoint of the averages")
    ap.add_argument("--save", default=None, help="write the validation checkpoints here (torch.save)")
    ap.add_argument("--combine", nargs="+", default=None, help="evaluate ensembles of these --save files instead")
    a = parse(ap, argv)
    import torch

    from onis.dynamics.train import TransferModel, load_model
    from onis.evaluate.selection import rollout_validator, true_skills

    cfg = load_cfg(a, heldout_overrides(a))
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
        if late:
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

        model = train_with_true_skills(cfg, a.s_onis, validate)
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
        if late:
            report(f"ens_from{a.from_step}", late)
            report(f"swa_from{a.from_step}", [weight_average(late)])
    write_result(a, {"train_m": list(cfg.dynamics.train_m), "seed": cfg.skill_transfer.seed,
                     "vq": cfg.dynamics_encoder.vq, "heldout_episodes": a.episodes, "rows": rows})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
