"""The scripted expert on every order of the long-horizon scene (``onis.constants.TASK_SETS
["long_horizon"]``): subtasks completed, steps, and the subtask it stopped at (and the one before
it), per order, at one stationary offset m.  It bounds what any learnt controller can reach on
``tbl: long_horizon`` (the datasets record the expert; the eval demonstrations are its episodes).

    python scripts/probe_long_horizon_expert.py --m 0.0 [--m 0.3] [--steps 250]
"""
from __future__ import annotations

import argparse
import collections


def run(m: float, steps: int | None) -> list[tuple[int, int, int, str | None, str | None]]:
    from onis.constants import TASK_SETS
    from onis.envs import DynamicsParams, Expert, MultiStageMetaWorld

    out = []
    for tid, order in TASK_SETS["long_horizon"].tasks.items():
        env = MultiStageMetaWorld(scene="long_horizon", subtasks=order, dynamics=DynamicsParams(m=m, b=0.0, l=m),
                                  max_steps_per_subtask=steps, seed=tid)
        expert = Expert(env)
        obs, info = env.reset(seed=tid)
        while True:
            obs, _, term, trunc, info = env.step(expert.act(obs, info))
            if term or trunc:
                break
        nc = int(info["n_completed"])
        out.append((tid, nc, int(env.t), order[nc] if nc < len(order) else None, order[nc - 1] if nc else None))
        env.close()
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--m", type=float, action="append", help="stationary offset(s) m (default 0)")
    ap.add_argument("--steps", type=int, default=None, help="max_steps_per_subtask (default: the scene's)")
    args = ap.parse_args()
    for m in args.m or [0.0]:
        rows = run(m, args.steps)
        for tid, nc, t, stuck, prev in rows:
            print(f"m={m:+.2f} task {tid}: {nc}/10 in {t} steps" + (f", stopped at {stuck!r} after {prev!r}" if stuck else ""))
        full = sum(nc == 10 for _, nc, *_ in rows)
        stops = collections.Counter(stuck for *_, stuck, _ in rows if stuck)
        print(f"m={m:+.2f}: {full} of {len(rows)} orders complete; mean {sum(r[1] for r in rows) / len(rows):.2f} "
              f"subtasks; stopped at {dict(stops)}")


if __name__ == "__main__":
    main()
