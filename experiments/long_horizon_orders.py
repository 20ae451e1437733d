"""The long-horizon scene's 16 train orders: chosen so that they cover the scene (the coverage
rule, :func:`onis.constants.coverage_gaps`: every subtask begins one, every subtask follows every
other in one) while none begins with an eval order's first two subtasks.  Greedy, seeded: one
order per first subtask, then six more; each is the best of ``--draws`` random orders by the
subtask pairs it adds.  Prints the orders (written down in ``onis/constants.py``) and their
coverage table (docs/experiments.md) and checks that the written-down split is the one drawn.

    python experiments/long_horizon_orders.py
"""
from __future__ import annotations

import random

from _common import parse, parser, write_result


def pairs(o: str) -> set:
    return {(o[i], o[i + 1]) for i in range(len(o) - 1)}


def draw_orders(eval_orders, n_subtasks: int = 10, n_orders: int = 16, draws: int = 3000, seed: int = 0) -> list:
    """Orders as digit strings (digit i = subtask i)."""
    digits = [str(i) for i in range(n_subtasks)]
    banned = {e[:2] for e in eval_orders}
    rng = random.Random(seed)
    orders: list = []
    covered: set = set()
    for first in digits + [None] * (n_orders - n_subtasks):
        best = None
        for _ in range(draws):
            rest = [d for d in digits if d != first]
            rng.shuffle(rest)
            o = "".join(([first] if first else []) + rest)[:n_subtasks]
            if o[:2] in banned or o in eval_orders or o in orders:
                continue
            gain = len(pairs(o) - covered)
            if best is None or gain > best[0]:
                best = (gain, o)
        orders.append(best[1])
        covered |= pairs(best[1])
    return orders


def coverage_table(names, orders) -> list:
    """Per subtask: the train orders it begins, the subtasks it follows / precedes directly."""
    rows = []
    for i, n in enumerate(names):
        d = str(i)
        rows.append({"subtask": n, "begins": sum(o[0] == d for o in orders),
                     "follows": len({a for o in orders for a, b in pairs(o) if b == d}),
                     "precedes": len({b for o in orders for a, b in pairs(o) if a == d})})
    return rows


def main(argv=None) -> int:
    ap = parser(__doc__, "long_horizon_orders")
    ap.add_argument("--draws", type=int, default=3000)
    ap.add_argument("--seed", type=int, default=0)
    a = parse(ap, argv)
    from onis import constants as C

    names = C.SCENE_SUBTASKS["long_horizon"]
    orders = draw_orders(C._LONG_HORIZON_EVAL, len(names), len(C._LONG_HORIZON_TRAIN), a.draws, a.seed)
    table = coverage_table(names, orders)
    print("| subtask | train orders it begins | subtasks it directly follows (of 9) | precedes (of 9) |")
    print("|---|---:|---:|---:|")
    for r in table:
        print(f"| {r['subtask']} | {r['begins']} | {r['follows']} | {r['precedes']} |")
    gaps = C.coverage_gaps(names, [tuple(names[int(c)] for c in o) for o in orders])
    print("orders:", orders, "gaps:", gaps or "none")
    write_result(a, {"orders": orders, "coverage": table, "gaps": gaps,
                     "written_down": list(C._LONG_HORIZON_TRAIN) == orders})
    if list(C._LONG_HORIZON_TRAIN) != orders:
        raise SystemExit("onis/constants.py's _LONG_HORIZON_TRAIN is not the split drawn here")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
