"""Which collection noise (``data.expert_noise``, ``data.expert_noise_rho``) lets pi_tr carry out
its skills, in the trained dynamics and BEYOND them; chosen without the eval dynamics.

For each ``--noise SIGMA:RHO[:recorded]`` the train episodes are collected in memory with that
noise on the EXECUTED arm action (DART: the recorded label stays the clean expert action), and
Algorithm 1 trains with the true skills on the configs with |m| <= ``--train-max`` (the held-out
protocol of experiments/_heldout.py); ``:recorded`` gives psi_enc the recorded instead of the
executed actions.  Recorded per noise: the validation curve (``skill_transfer.selection``, in the
trained range) and pi_tr's held-out score on the train tasks at each fixed |m| of ``--test-m``.

``--train-max 0.3`` trains on every config (the validation curve of the full data: DART against
clean data, ``--noise 0:0 --noise 0.1:0``).  Needs a finished run's S-OnIS checkpoint (its
z_L are the true skills), S-OnIS labels and the data index:

    python experiments/collection_noise.py --profile quick \\
        --noise 0.1:0:recorded --noise 0.1:0 --noise 0.1:0.9 --noise 0.2:0.95
    python experiments/collection_noise.py --profile quick --train-max 0.3 --test-m 0 --every 500 \\
        --noise 0:0 --noise 0.1:0 --out results/experiments/collection_noise_full_range.json
"""
from __future__ import annotations

import json

from _common import load_cfg, parse, parser, write_result
from _heldout import add_heldout_args, heldout_overrides, heldout_specs, train_with_true_skills, true_skill_score


def main(argv=None) -> int:
    ap = parser(__doc__, "collection_noise")
    add_heldout_args(ap, test_m=(0.0, 0.25, 0.3), steps=None, every=None)
    ap.add_argument("--noise", action="append", default=None, metavar="SIGMA:RHO[:recorded]",
                    help="collection noise std and AR(1) coefficient (default: 0:0, 0.1:0, 0.1:0.9, 0.2:0.95)")
    a = parse(ap, argv)
    from onis.evaluate.selection import rollout_validator, true_skills

    cfg = load_cfg(a, heldout_overrides(a))
    validate = rollout_validator(cfg, "s_onis", a.labels, a.index)   # selection inside the reduced range
    skill_set, skill_of = true_skills(cfg, "s_onis", a.labels, a.index)
    rows = []
    for v in a.noise or ["0:0", "0.1:0", "0.1:0.9", "0.2:0.95"]:
        parts = v.split(":")
        sigma, rho, recorded = float(parts[0]), float(parts[1]), parts[2:] == ["recorded"]
        model = train_with_true_skills(cfg, a.s_onis, validate, sigma, rho, recorded_actions=recorded)
        h = model.history
        row = {"sigma": sigma, "rho": rho, "tau_actions": "recorded" if recorded else "executed",
               "val_step": h["val_step"], "val_score": [round(s, 3) for s in h["val_score"]],
               "selected_step": h.get("selected_step"), "heldout": {}}
        for (m, K), specs in heldout_specs(a.test_m, a.K, a.episodes).items():
            row["heldout"][f"|m|={m:g} K={K}"] = true_skill_score(cfg, model, skill_set, skill_of, specs)
        rows.append(row)
        print(json.dumps(row), flush=True)
    write_result(a, {"train_m": list(cfg.dynamics.train_m), "steps": cfg.skill_transfer.steps,
                     "episodes_per_cell": a.episodes, "rows": rows})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
