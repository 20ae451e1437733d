"""``onis`` subcommands of the report: tables and figures, the between-seed spread, and the
aggregate targets (e.g. ``ablations``)."""

from __future__ import annotations

import os
import sys

from onis.cli.base import arg, command, finish, log, tracked


_REPORT_INPUTS = {"semantic_eval": "semantic_eval_path", "oneshot": "oneshot_paths", "seeds": "seed_paths",
                  "seed_spread": "seed_spread_path",
                  "metrics": "metrics_path", "gallery": "gallery_path", "training": "training_paths",
                  "ablations": "ablation_paths", "robustness": "robustness_paths", "maps": "maps_path",
                  "plots": "plots_dir", "finetuned": "finetuned_paths"}


@command("report", "write results/tables.md and paper_figures/*.png from the artifacts",
         arg("--index", required=True, help="dataset index JSON"),
         arg("--eval-demos", default=None, help="eval demos HDF5 (for the multi-stage figure)"),
         arg("--backbone", default=None, help="CLIP backbone record, e.g. results/clip/backbone.json"),
         arg("--semantic-eval", default=None, help="semantic skills results, e.g. results/skills/semantic_eval.json"),
         arg("--oneshot", nargs="*", default=(), help="one-shot evaluation results, e.g. results/eval/onis_s_onis_video.json"),
         arg("--seeds", nargs="*", default=(), help="the seed variants' results of the --oneshot evaluations "
             "(results/seeds/seed<N>/eval/*.json): every cell becomes the mean over the training seeds"),
         arg("--seed-spread", default=None, help="between-seed spread, e.g. results/seeds/spread.json"),
         arg("--gallery", default=None, help="rollout gallery manifest, e.g. paper_figures/gallery.json"),
         arg("--training", nargs="*", default=(), help="trained models whose curves the report shows, e.g. "
             "results/dynamics/transfer_s_onis.pt results/baselines/bcz.pt"),
         arg("--ablations", nargs="*", default=(), help="the ablation variants' evaluation results "
             "(results/variants/<name>/eval/*.json; onis.variants)"),
         arg("--robustness", nargs="*", default=(), help="fig:dynamics_robustness results, e.g. "
             "results/eval/robust_s_onis_language.json"),
         arg("--maps", default=None, help="the semantic-space maps' points, e.g. results/eval/embedding_maps.json"),
         arg("--finetuned", nargs="*", default=(), help="S-OnIS w/ fine-tune results of the main run (the real-world "
             "stand-in's reference row), e.g. results/eval/onis_s_onis_video_finetuned.json"),
         arg("--out", required=True, help="tables markdown, e.g. results/tables.md"),
         arg("--metrics", default=None, help="every number of the one-shot tables, e.g. results/metrics.json"),
         arg("--figures", required=True, help="figure directory, e.g. paper_figures/"),
         arg("--plots", default=None, help="plot data directory (DVC plots), e.g. results/plots"))
def cmd_report(args, cfg):
    from onis.report import write_report

    # flag -> write_report's keyword (lists for the nargs flags); absent flags are left out
    kw = {key: (list(v) if isinstance(v, (list, tuple)) else v)
          for flag, key in _REPORT_INPUTS.items() if (v := getattr(args, flag, None))}
    if getattr(args, "backbone", None):
        from onis.clip.backbone import record_label

        kw["backbone"] = record_label(args.backbone)
    if getattr(args, "ablations", None):
        from onis.variants import ABLATION_TABLES, PAPER_MODEL, VARIANTS

        kw.update(variants=VARIANTS, ablation_tables=ABLATION_TABLES, paper_model=PAPER_MODEL)
    kw["provenance"] = provenance_summary(args, cfg)
    with tracked(args.stage, cfg, args, {"out": args.out}) as rec:
        info = write_report(cfg, index_path=args.index, eval_demos_path=args.eval_demos,
                            out_path=args.out, figures_dir=args.figures, **kw)
        rec.log_artifact(args.out)
        if info.get("metrics"):
            rec.log_artifact(info["metrics"])
        for f in info.get("figures", []):
            rec.log_artifact(f, "figures")
        finish(rec, None, args)
    return 0


def provenance_summary(args, cfg) -> dict | None:
    """The provenance of the jobs upstream of the report stage (:meth:`onis.pipeline.Pipeline.provenance`);
    None when this report runs outside the pipeline (no ``--provenance`` of its own)."""
    if not getattr(args, "provenance", None):
        return None
    from onis.pipeline import Pipeline
    from onis.utils.provenance import summary

    pipe = Pipeline.from_params(args.params, profile=cfg.profile)
    jobs = pipe.provenance(args.stage)
    res = summary(jobs)
    stale = len(jobs) - res["current"]
    (log.warning if stale else log.info)("report: %d of %d upstream jobs made by the current code and params%s",
                                         res["current"], len(jobs), f"; {stale} stale or missing" if stale else "")
    return res


@command("seed-spread", "between-seed range of the OnIS cells of Tables 1/2: the main run and the seed variants",
         arg("--main", nargs="+", required=True, help="the main run's results/eval/onis_*.json"),
         arg("--replicates", nargs="*", default=[], help="the seed variants' onis_*.json (results/seeds/seed<N>/eval/)"),
         arg("--out", required=True, help="output JSON, e.g. results/seeds/spread.json"))
def cmd_seed_spread(args, cfg):
    from onis.report.seeds_table import spread
    from onis.utils.io import atomic_write_json
    from onis.variants import SEED_KEYS, VARIANTS

    roots = {v.out_root + "/": v.name for v in VARIANTS if v.group == "seeds"}
    runs: dict[str, list[str]] = {"main": list(args.main)}
    for p in args.replicates:
        name = next((n for r, n in roots.items() if p.startswith(r)), None)
        if name is None:
            raise SystemExit(f"onis seed-spread: {p} lies under no seed variant's root ({sorted(roots)})")
        runs.setdefault(name, []).append(p)
    with tracked(args.stage, cfg, args, {"out": args.out}) as rec:
        res = spread(runs, SEED_KEYS)
        atomic_write_json(args.out, res)
        log.info("seed-spread: runs %s -> %s", res["runs"], args.out)
        finish(rec, None, args)
    return 0


@command("aggregate", "aggregate target (no-op: its inputs are the work), e.g. ablations",
         arg("name", help="aggregate stage name"), arg("--params", default="params.yaml"),
         arg("--profile", default=None, help="default: the profile named in params.yaml"), config=False)
def cmd_aggregate(args, cfg):
    from onis.pipeline import Pipeline

    pipe = Pipeline.from_params(args.params, profile=args.profile)
    paths = pipe.inputs(pipe.stage(args.name))
    missing = [p for p in paths if not os.path.exists(p)]
    if missing:
        print(f"onis aggregate {args.name}: missing inputs {missing}", file=sys.stderr)
        return 1
    print(f"{args.name}: up to date ({len(paths)} inputs)")
    return 0
