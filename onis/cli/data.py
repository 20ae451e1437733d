"""``onis`` subcommands of the data stages: the expert datasets, the annotated subset, the
eval and validation demonstrations, the dataset index, and a schema check."""

from __future__ import annotations

import time

from onis.cli.base import arg, command, finish, log, short, tracked


def generate(kind: str, args, cfg, fn_name: str, *fn_args) -> int:
    from onis.data import generate, schema
    from onis.utils.io import atomic_path

    t0 = time.time()
    with tracked(args.stage, cfg, args, {"out": args.out}) as rec:
        with atomic_path(args.out) as tmp:
            stats = getattr(generate, fn_name)(cfg, *fn_args, tmp)
            schema.validate_file(tmp)
        stats = dict(stats or {})
        stats["path"] = args.out
        stats.setdefault("seconds", time.time() - t0)
        log.info("%s: wrote %s in %.1fs: %s", kind, args.out, time.time() - t0, short(stats))
        finish(rec, stats, args)
    return 0


@command("generate-data", "generate the expert dataset of one stationary dynamics config",
         arg("--config-id", type=int, required=True, help="index into dynamics.train_m"),
         arg("--out", required=True, help="output HDF5, e.g. results/data/cfg0.h5"))
def cmd_generate_data(args, cfg):
    n = len(cfg.dynamics.train_m)
    if not 0 <= args.config_id < n:
        raise SystemExit(f"onis generate-data: --config-id {args.config_id}: must be in [0, {n - 1}]")
    return generate("generate_data", args, cfg, "generate_config_dataset", args.config_id)


@command("generate-annotated", "generate the annotated subset (subtask-level instructions)",
         arg("--out", required=True, help="output HDF5, e.g. results/data/annotated.h5"))
def cmd_generate_annotated(args, cfg):
    return generate("generate_annotated", args, cfg, "generate_annotated")


@command("generate-eval-demos", "generate the one-shot demonstrations of the eval tasks",
         arg("--out", required=True, help="output HDF5, e.g. results/data/eval_demos.h5"))
def cmd_generate_eval_demos(args, cfg):
    return generate("generate_eval_demos", args, cfg, "generate_eval_demos")


@command("generate-val-demos", "generate the validation demonstrations of the train tasks (model selection)",
         arg("--out", required=True, help="output HDF5, e.g. results/data/val_demos.h5"))
def cmd_generate_val_demos(args, cfg):
    return generate("generate_val_demos", args, cfg, "generate_val_demos")


@command("index-data", "validate dataset files and write the dataset index",
         arg("--data", nargs="+", required=True, help="HDF5 dataset files"),
         arg("--out", required=True, help="output JSON, e.g. results/data/index.json"))
def cmd_index_data(args, cfg):
    from onis.data import index

    with tracked(args.stage, cfg, args, {"out": args.out}) as rec:
        # build_index validates every file (onis.data.schema) before indexing it
        stats = index.build_index(list(args.data), args.out)  # writes atomically
        log.info("index-data: %d files -> %s", len(args.data), args.out)
        finish(rec, dict((stats or {}).get("totals", {})), args)
    return 0


@command("validate-data", "check HDF5 dataset files against the schema",
         arg("paths", nargs="+", help="HDF5 files"), config=False)
def cmd_validate_data(args, cfg):
    from onis.data.schema import SchemaError, validate_file

    bad = 0
    for p in args.paths:
        try:
            validate_file(p)
            print(f"ok      {p}")
        except (SchemaError, OSError) as e:
            bad += 1
            print(f"INVALID {p}: {e}")
    return 1 if bad else 0
