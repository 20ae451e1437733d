"""Does a trained baseline read its instruction?  On the k = 1 prefixes of the TRAIN episodes
(one-clause instructions; ``baselines.prefixes``), per first subtask: the action error over the
first ``--steps`` steps given the episode's own instruction (teacher-forced: the recorded states
and executed actions as context), and how far the actions move when the instruction is replaced
by each other one-clause instruction, beside the size of the actions.  A model that ignores its
conditioning acts the same for every instruction and must fail the first subtasks it does not
default to.  Language baselines with a context window (DT, Multi-DT); no rollout, no eval task.

    python experiments/baselines_context_sensitivity.py --baseline dt_language \\
        --checkpoint results/baselines/dt_language.pt --models results
"""
from __future__ import annotations

import os

import numpy as np

from _common import load_cfg, parse, parser, write_result


def main(argv=None) -> int:
    ap = parser(__doc__, "baselines_context_sensitivity")
    ap.add_argument("--baseline", required=True, help="dt_language | mgdt_language")
    ap.add_argument("--checkpoint", required=True)
    ap.add_argument("--models", default="results", help="artifact root of the data (default results/)")
    ap.add_argument("--steps", type=int, default=10, help="first steps of each episode (default 10)")
    a = parse(ap, argv)
    import torch

    from onis.baselines import common
    from onis.baselines.stage import load_baseline
    from onis.clip import load_backbone
    from onis.data.index import DatasetIndex

    load_cfg(a)
    under = lambda p: os.path.join(a.models, p)  # noqa: E731
    model, _ = load_baseline(a.baseline, a.checkpoint)
    if not hasattr(model, "context_len"):
        raise SystemExit(f"{a.baseline}: not a DT (this probe feeds a context window)")
    idx = DatasetIndex(under("data/index.json"))
    emb = {f"cfg{c}": under(f"clip/emb_cfg{c}.h5") for c in sorted({ep.config_id for ep in idx})}
    idx.close()
    ts = common.load_train_set(under("data/index.json"), emb, load_backbone(under("clip/backbone.json")), prefixes=True)
    clauses = [s for s in ts.instructions if all(sep not in s for sep in (",", " then ", " and "))]
    texts = torch.as_tensor(ts.texts[[ts.instructions.index(c) for c in clauses]])
    mean, std = model.state_mean.numpy(), model.state_std.numpy()
    rows = []
    with torch.no_grad():
        for own, clause in enumerate(clauses):
            err, move, size = [], [], []
            for e in np.flatnonzero(ts.instr == ts.instructions.index(clause)):
                L = min(len(ts.states[e]), a.steps, model.context_len)
                S = torch.as_tensor((ts.states[e][None, :L] - mean) / std)
                X = torch.as_tensor((ts.executed or ts.actions)[e][None, :L])
                R, T = torch.as_tensor(ts.rtg[e][None, :L]), torch.arange(L)[None]
                out = np.stack([model(S, texts[i:i + 1], X, R, T)["action"][0].numpy() for i in range(len(clauses))])
                err.append(float(((out[own] - ts.actions[e][:L]) ** 2).mean()))
                move.append(float(np.mean([np.abs(out[i] - out[own]).mean() for i in range(len(clauses)) if i != own])))
                size.append(float(np.abs(ts.actions[e][:L]).mean()))
            rows.append({"first_subtask": clause, "episodes": len(err), "action_mse": round(float(np.mean(err)), 4),
                         "action_change_other_instruction": round(float(np.mean(move)), 4),
                         "action_size": round(float(np.mean(size)), 4)})
            print(rows[-1], flush=True)
    write_result(a, {"baseline": a.baseline, "checkpoint": a.checkpoint, "steps": a.steps, "rows": rows})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
