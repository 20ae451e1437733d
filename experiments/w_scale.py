"""How much the non-stationarity levels matter at a given ``env.w_scale``: the scripted expert
that compensates w_t and the same expert blind to it, per level, on the Tables 1/2 episodes (eval
tasks, ``evaluation.seed``; no demonstration and no trained model is read), for each
``--w-scale``.  The paper executes ``a_t + w_t`` (w_scale 1.0); the setting to keep is the nearest
to the paper's at which the compensating expert stays >= 95% full-task at every level.

    python experiments/w_scale.py --profile quick --w-scale 0.8 1.0 --episodes 16 --K 1 4
"""
from __future__ import annotations

from _common import load_cfg, parse, parser, write_result


def main(argv=None) -> int:
    ap = parser(__doc__, "w_scale")
    ap.add_argument("--w-scale", type=float, nargs="+", default=[0.8, 1.0])
    ap.add_argument("--episodes", type=int, default=16, help="episodes per (K, level) cell")
    ap.add_argument("--K", type=int, nargs="+", default=[1, 4])
    a = parse(ap, argv)

    from onis.constants import LEVELS
    from onis.evaluate.harness import evaluate, summarise
    from onis.evaluate.oracle import ExpertPolicy
    from onis.evaluate.stage import env_kwargs, specs_from_config

    rows = []
    for ws in a.w_scale:
        cfg = load_cfg(a, {"env.w_scale": ws, "evaluation.episodes_per_cell": a.episodes, "evaluation.K": a.K})
        specs = specs_from_config(cfg)
        for comp in (True, False):
            res = evaluate(ExpertPolicy(compensate=comp), specs, env_kwargs(cfg), batch=cfg.evaluation.batch,
                           progress=False)
            for s in summarise(res):
                full = [r.success for r in res if r.K == s["K"] and r.level == s["level"]]
                rows.append({"w_scale": ws, "expert": "compensating" if comp else "blind", "K": s["K"],
                             "level": s["level"], "score": round(s["score"], 4),
                             "full": round(sum(full) / len(full), 4), "episodes": len(full)})
    levels = [lv for lv in LEVELS if any(r["level"] == lv for r in rows)]
    print("| w_scale | expert | K | " + " | ".join(levels) + " |")
    print("|---|---|---|" + "---:|" * len(levels))
    for ws in a.w_scale:
        for ex in ("compensating", "blind"):
            for K in a.K:
                cell = {r["level"]: r for r in rows if (r["w_scale"], r["expert"], r["K"]) == (ws, ex, K)}
                vals = [f"{100 * cell[lv]['full']:.0f} ({100 * cell[lv]['score']:.0f})" if lv in cell else "–"
                        for lv in levels]
                print(f"| {ws} | {ex} | {K} | " + " | ".join(vals) + " |")
    write_result(a, {"episodes_per_cell": a.episodes, "K": a.K, "rows": rows})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
