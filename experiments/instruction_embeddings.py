"""How well Phi_L of a whole episode-level instruction tells the scene's task orders apart, against
its clauses' embeddings: for the train instructions (and the eval tasks' one-clause instructions),
the cosine between every pair of sentence embeddings and the groups of instructions whose
embeddings are (nearly) the same (cosine >= ``--same``).  An instruction context that cannot tell
two orders apart cannot tell a policy which subtask comes next: what U-OnIS's theta_l and every
language baseline read (``skills.u_onis.language_context``).

Needs a finished run's ``backbone.json``:

    python experiments/instruction_embeddings.py --profile quick
"""
from __future__ import annotations

import json

import numpy as np

from _common import load_cfg, parse, parser, write_result


def groups(S: np.ndarray, same: float) -> list[list[int]]:
    """Instructions whose embeddings have cosine >= ``same`` with a group's first member."""
    out: list[list[int]] = []
    for i in range(len(S)):
        for g in out:
            if S[i, g[0]] >= same:
                g.append(i)
                break
        else:
            out.append([i])
    return out


def main(argv=None) -> int:
    ap = parser(__doc__, "instruction_embeddings")
    ap.add_argument("--backbone", default="results/clip/backbone.json")
    ap.add_argument("--same", type=float, default=0.99, help="cosine at which two embeddings count as the same")
    a = parse(ap, argv)
    cfg = load_cfg(a)
    import torch

    from onis.clip import load_backbone
    from onis.clip.backbone import backbone_name
    from onis.constants import task_set
    from onis.data.instructions import episode_instruction, split_clauses

    with open(a.backbone) as f:
        bb = load_backbone(json.load(f))
    ts = task_set(cfg)
    train = [episode_instruction(ts.tasks[i]) for i in ts.train_ids]
    one = sorted({episode_instruction(ts.tasks[i][:1]) for i in ts.eval_ids})
    full_of_one = {o: [episode_instruction(ts.tasks[i]) for i in ts.eval_ids if episode_instruction(ts.tasks[i][:1]) == o]
                   for o in one}

    def cos(texts):
        with torch.no_grad():
            e = torch.nn.functional.normalize(bb.encode_text(texts).float(), dim=-1)
        return (e @ e.T).numpy()

    S = cos(train)
    off = S[~np.eye(len(train), dtype=bool)]
    g = groups(S, a.same)
    clauses = sorted({c for s in train for c in split_clauses(s)})
    C = cos(clauses)
    coff = C[~np.eye(len(clauses), dtype=bool)]
    evals = sorted({s for v in full_of_one.values() for s in v})
    E = cos(one + evals)
    result = {
        "backbone": backbone_name(bb),
        "train_instructions": len(train), "same": a.same,
        "sentence": {"cosine_min": round(float(off.min()), 3), "cosine_mean": round(float(off.mean()), 3),
                     "cosine_max": round(float(off.max()), 3), "groups": len(g),
                     "group_members": [[train[i] for i in gr] for gr in g if len(gr) > 1]},
        "clauses": {"n": len(clauses), "cosine_max": round(float(coff.max()), 3), "cosine_mean": round(float(coff.mean()), 3)},
        "one_clause_vs_full": {o: [round(float(E[one.index(o), len(one) + evals.index(s)]), 3) for s in full_of_one[o]]
                               for o in one},
    }
    print(json.dumps({k: v for k, v in result.items() if k != "sentence"} | {"groups": len(g)}, indent=1), flush=True)
    write_result(a, result)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
