"""The scripted expert on every order of the long-horizon scene (``onis.constants.TASK_SETS
["long_horizon"]``, the 24 orders of its 10 subtasks): subtasks completed, steps, and the subtask
it stopped at (and the one before it), per order, at each stationary offset ``--m``.  It bounds
what any learnt controller can reach on ``tbl: long_horizon`` (the datasets record this expert;
the eval demonstrations are its episodes).  The env is the pipeline variant ``long_horizon``'s
(onis/variants.py: 250 steps per subtask); episode seed = task id, no trained model is read.

    python experiments/long_horizon_expert.py --m 0 -0.3 0.3
"""
from __future__ import annotations

import collections

from _common import load_cfg, parse, parser, write_result


def run(cfg, m: float, orders: int | None) -> list[dict]:
    import onis.envs as api
    from onis.constants import TASK_SETS
    from onis.data import generate

    out = []
    for tid, order in list(TASK_SETS["long_horizon"].tasks.items())[:orders]:
        env = generate.make_env(api, cfg, order, api.DynamicsParams(m=m, b=0.0, l=m), tid)
        expert = api.Expert(env)
        obs, info = env.reset(seed=tid)
        while True:
            obs, _, term, trunc, info = env.step(expert.act(obs, info))
            if term or trunc:
                break
        nc = int(info["n_completed"])
        out.append({"task_id": tid, "completed": nc, "K": len(order), "steps": int(env.t),
                    "stopped_at": order[nc] if nc < len(order) else None, "after": order[nc - 1] if nc else None})
        env.close()
    return out


def main(argv=None) -> int:
    ap = parser(__doc__, "long_horizon_expert")
    ap.set_defaults(variant="long_horizon")
    ap.add_argument("--m", type=float, nargs="+", default=[0.0, -0.3, 0.3], help="stationary offsets m")
    ap.add_argument("--orders", type=int, default=None, help="the first n of the 24 orders (default: all)")
    ap.add_argument("--steps", type=int, default=None, help="env.max_steps_per_subtask (default: the variant's)")
    a = parse(ap, argv)
    cfg = load_cfg(a, {} if a.steps is None else {"env.max_steps_per_subtask": a.steps})
    result = {"max_steps_per_subtask": cfg.env.max_steps_per_subtask, "offsets": []}
    for m in a.m:
        rows = run(cfg, m, a.orders)
        for r in rows:
            print(f"m={m:+.2f} task {r['task_id']}: {r['completed']}/{r['K']} in {r['steps']} steps"
                  + (f", stopped at {r['stopped_at']!r} after {r['after']!r}" if r["stopped_at"] else ""))
        full = sum(r["completed"] == r["K"] for r in rows)
        mean = sum(r["completed"] for r in rows) / len(rows)
        stops = dict(collections.Counter(r["stopped_at"] for r in rows if r["stopped_at"]))
        print(f"m={m:+.2f}: {full} of {len(rows)} orders complete; mean {mean:.2f} subtasks; stopped at {stops}",
              flush=True)
        result["offsets"].append({"m": m, "orders": len(rows), "complete": full, "mean_completed": round(mean, 3),
                                  "stopped_at": stops, "episodes": rows})
    write_result(a, result)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
