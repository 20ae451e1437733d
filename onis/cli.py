"""``onis`` command line: one subcommand per pipeline stage, plus tooling.

Each subcommand is one function registered with ``@command(name, help, *args)``; the
function gets ``(args, cfg)`` (``cfg`` is the validated :class:`onis.config.Config` when
the command declares ``config=True``, else ``None``) and returns an exit code (or None).
To add a subcommand (e.g. the env's ``env-info``): write such a function here, or in a
module listed in ``COMMAND_MODULES`` (imported when the CLI starts).

Stage commands share ``--params``, ``--profile``, ``--threads``, ``--log``, ``--stage`` and
``--set``; their inputs are named flags (:data:`INPUTS`, the names of
``onis.pipeline.Stage.inputs``) and their outputs too (``--out``, ``--metrics``).
``--threads N`` sets OMP/MKL/OpenBLAS/NumExpr thread counts before numpy/torch are
imported (Snakemake does the same from a rule's ``threads``, so a command behaves the
same inside and outside Snakemake); ``--log PATH`` also writes the log to PATH.
Heavy modules are imported inside the command functions, so ``onis --help`` is fast.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import os
import sys
import time
from dataclasses import dataclass
from typing import Any, Callable

log = logging.getLogger("onis")

THREAD_VARS = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMEXPR_NUM_THREADS",
               "VECLIB_MAXIMUM_THREADS")
# modules that register more subcommands with @command when imported (if they exist)
COMMAND_MODULES: tuple[str, ...] = ("onis.cli_clip", "onis.cli_skills", "onis.cli_eval", "onis.cli_baselines")


@dataclass
class _Command:
    name: str
    help: str
    func: Callable[[argparse.Namespace, Any], int | None]
    args: tuple
    config: bool
    stage: str | None


COMMANDS: dict[str, _Command] = {}


def arg(*flags, **kw):
    """An argparse argument spec for ``@command``."""
    return flags, kw


def command(name: str, help: str, *args, config: bool = True, stage: str | None = None):
    """Register ``func(args, cfg)`` as subcommand ``name``.

    ``config=True`` adds ``--params/--profile/--threads/--log`` and loads the config;
    ``stage`` names the pipeline stage (for MLflow; default: name with ``_``).
    """

    def deco(func):
        if name in COMMANDS:
            raise ValueError(f"subcommand {name} registered twice")
        COMMANDS[name] = _Command(name, help, func, args, config, stage)
        return func

    return deco


# --------------------------------------------------------------------------- helpers
def set_threads(n: int) -> None:
    for var in THREAD_VARS:
        os.environ[var] = str(n)
    try:  # already imported (e.g. in tests): also set torch's intra-op pool
        if "torch" in sys.modules:
            sys.modules["torch"].set_num_threads(n)
    except Exception:  # pragma: no cover
        pass


def setup_logging(log_path: str | None, verbose: bool = False) -> None:
    root = logging.getLogger()
    root.setLevel(logging.DEBUG if verbose else logging.INFO)
    fmt = logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s", "%Y-%m-%d %H:%M:%S")
    for h in list(root.handlers):
        if getattr(h, "_onis", False):
            root.removeHandler(h)
            h.close()
    handlers: list[logging.Handler] = [logging.StreamHandler(sys.stderr)]
    if log_path:
        os.makedirs(os.path.dirname(os.path.abspath(log_path)), exist_ok=True)
        handlers.append(logging.FileHandler(log_path, mode="w"))
    for h in handlers:
        h.setFormatter(fmt)
        h._onis = True  # type: ignore[attr-defined]
        root.addHandler(h)
    logging.captureWarnings(True)
    for noisy in ("matplotlib", "PIL", "alembic", "urllib3", "git", "OpenGL"):
        logging.getLogger(noisy).setLevel(logging.WARNING)


def _tracked(stage: str, cfg, args, tags: dict | None = None):
    from onis import tracking

    over = {"overrides": " ".join(getattr(args, "overrides", None) or [])} if getattr(args, "overrides", None) else {}
    return tracking.run(stage, cfg, tags={"command": " ".join(sys.argv[1:])[:5000], **over, **(tags or {})})


# --------------------------------------------------------------------------- named inputs
# every input flag of a stage command, once: onis.pipeline renders Stage.inputs {name: path(s)}
# as --<name> PATH...; the command reads them into an onis.skills.common.Inputs
_ENC_ARTIFACTS = {"labels": "skill labels HDF5, e.g. results/skills/labels_{e}.h5",
                  "decoder": "skill decoder checkpoint, e.g. results/skills/decoder_{e}.pt",
                  "transfer": "skill transfer checkpoint, e.g. results/dynamics/transfer_{e}.pt"}
INPUTS: dict[str, tuple] = {
    "index": arg("--index", required=True, help="dataset index, e.g. results/data/index.json"),
    "backbone": arg("--backbone", default=None, help="CLIP backbone record, e.g. results/clip/backbone.json"),
    "emb": arg("--emb", nargs="+", default=[], help="frame embeddings (results/clip/emb_*.h5; each file says "
                                                     "which dataset it embeds)"),
    "s_onis": arg("--s-onis", default=None, help="S-OnIS checkpoint, e.g. results/skills/s_onis.pt"),
    "u_onis": arg("--u-onis", default=None, help="U-OnIS checkpoint, e.g. results/skills/u_onis.pt"),
    **{f"{kind}_{e}": arg(f"--{kind}-{e.replace('_', '-')}", default=None, help=h.format(e=e))
       for kind, h in _ENC_ARTIFACTS.items() for e in ("s_onis", "u_onis")},
    "checkpoint": arg("--checkpoint", default=None, help="baseline checkpoint, e.g. results/baselines/bcz.pt"),
}


def inputs(*names: str) -> tuple:
    """The argument specs of the named inputs ``names`` (for ``@command``)."""
    return tuple(INPUTS[n] for n in names)


def _stage(args, cfg, fn, *fn_args) -> int:
    """A stage command: ``fn(cfg, *fn_args, inputs, args.out, args.threads, rec)`` with the
    named inputs (``onis.skills.common.stage_inputs``), tracked as stage ``args.stage``."""
    from onis.skills.common import stage_inputs

    inputs = stage_inputs(args)
    stage = args.stage
    with _tracked(stage, cfg, args, {"out": args.out}) as rec:
        stats = fn(cfg, *fn_args, inputs, args.out, args.threads, rec)
        log.info("%s: wrote %s: %s", stage, args.out, _short(stats or {}))
        rec.log_artifact(args.out) if args.out.endswith(".json") else None
        _finish(rec, stats, args)
    return 0


def _finish(rec, stats: dict | None, args) -> None:
    if stats:
        rec.log_metrics(_flat_numbers(stats))
    if getattr(args, "log", None):
        for h in logging.getLogger().handlers:
            h.flush()
        rec.log_artifact(args.log, "logs")


def _flat_numbers(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flat_numbers(v, f"{prefix}{k}."))
        elif isinstance(v, (int, float)) and not isinstance(v, bool):
            out[f"{prefix}{k}"] = v
    return out


def _generate(kind: str, args, cfg, fn_name: str, *fn_args) -> int:
    from onis.data import generate, schema
    from onis.utils.io import atomic_path

    t0 = time.time()
    with _tracked(args.stage, cfg, args, {"out": args.out}) as rec:
        with atomic_path(args.out) as tmp:
            stats = getattr(generate, fn_name)(cfg, *fn_args, tmp)
            schema.validate_file(tmp)
        stats = dict(stats or {})
        stats["path"] = args.out
        stats.setdefault("seconds", time.time() - t0)
        log.info("%s: wrote %s in %.1fs: %s", kind, args.out, time.time() - t0, _short(stats))
        _finish(rec, stats, args)
    return 0


def _short(d: dict, n: int = 400) -> str:
    s = repr({k: v for k, v in d.items() if not isinstance(v, (list, dict))})
    return s if len(s) <= n else s[:n] + "..."


# --------------------------------------------------------------------------- data stages
@command("generate-data", "generate the expert dataset of one stationary dynamics config",
         arg("--config-id", type=int, required=True, help="index into dynamics.train_m"),
         arg("--out", required=True, help="output HDF5, e.g. results/data/cfg0.h5"))
def cmd_generate_data(args, cfg):
    n = len(cfg.dynamics.train_m)
    if not 0 <= args.config_id < n:
        raise SystemExit(f"onis generate-data: --config-id {args.config_id}: must be in [0, {n - 1}]")
    return _generate("generate_data", args, cfg, "generate_config_dataset", args.config_id)


@command("generate-annotated", "generate the annotated subset (subtask-level instructions)",
         arg("--out", required=True, help="output HDF5, e.g. results/data/annotated.h5"))
def cmd_generate_annotated(args, cfg):
    return _generate("generate_annotated", args, cfg, "generate_annotated")


@command("generate-eval-demos", "generate the one-shot demonstrations of the eval tasks",
         arg("--out", required=True, help="output HDF5, e.g. results/data/eval_demos.h5"))
def cmd_generate_eval_demos(args, cfg):
    return _generate("generate_eval_demos", args, cfg, "generate_eval_demos")


@command("generate-val-demos", "generate the validation demonstrations of the train tasks (model selection)",
         arg("--out", required=True, help="output HDF5, e.g. results/data/val_demos.h5"))
def cmd_generate_val_demos(args, cfg):
    return _generate("generate_val_demos", args, cfg, "generate_val_demos")


@command("index-data", "validate dataset files and write the dataset index",
         arg("--data", nargs="+", required=True, help="HDF5 dataset files"),
         arg("--out", required=True, help="output JSON, e.g. results/data/index.json"))
def cmd_index_data(args, cfg):
    from onis.data import index

    with _tracked(args.stage, cfg, args, {"out": args.out}) as rec:
        # build_index validates every file (onis.data.schema) before indexing it
        stats = index.build_index(list(args.data), args.out)  # writes atomically
        log.info("index-data: %d files -> %s", len(args.data), args.out)
        _finish(rec, dict((stats or {}).get("totals", {})), args)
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


# --------------------------------------------------------------------------- report
@command("report", "write results/tables.md and paper_figures/*.png from the artifacts",
         arg("--index", required=True, help="dataset index JSON"),
         arg("--eval-demos", default=None, help="eval demos HDF5 (for the multi-stage figure)"),
         arg("--backbone", default=None, help="CLIP backbone record, e.g. results/clip/backbone.json"),
         arg("--semantic-eval", default=None, help="semantic skills results, e.g. results/skills/semantic_eval.json"),
         arg("--oneshot", nargs="*", default=(), help="one-shot evaluation results, e.g. results/eval/onis_s_onis_video.json"),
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

    kw = {}
    if getattr(args, "backbone", None):
        from onis.clip.backbone import record_label

        kw["backbone"] = record_label(args.backbone)
    if getattr(args, "semantic_eval", None):
        kw["semantic_eval_path"] = args.semantic_eval
    if getattr(args, "oneshot", None):
        kw["oneshot_paths"] = list(args.oneshot)
    if getattr(args, "seed_spread", None):
        kw["seed_spread_path"] = args.seed_spread
    if getattr(args, "metrics", None):
        kw["metrics_path"] = args.metrics
    if getattr(args, "gallery", None):
        kw["gallery_path"] = args.gallery
    if getattr(args, "training", None):
        kw["training_paths"] = list(args.training)
    if getattr(args, "ablations", None):
        from onis.variants import ABLATION_TABLES, VARIANTS

        kw.update(ablation_paths=list(args.ablations), variants=VARIANTS, ablation_tables=ABLATION_TABLES)
    if getattr(args, "robustness", None):
        kw["robustness_paths"] = list(args.robustness)
    if getattr(args, "maps", None):
        kw["maps_path"] = args.maps
    if getattr(args, "plots", None):
        kw["plots_dir"] = args.plots
    if getattr(args, "finetuned", None):
        kw["finetuned_paths"] = list(args.finetuned)
    with _tracked(args.stage, cfg, args, {"out": args.out}) as rec:
        info = write_report(cfg, index_path=args.index, eval_demos_path=args.eval_demos,
                            out_path=args.out, figures_dir=args.figures, **kw)
        rec.log_artifact(args.out)
        if info.get("metrics"):
            rec.log_artifact(info["metrics"])
        for f in info.get("figures", []):
            rec.log_artifact(f, "figures")
        _finish(rec, None, args)
    return 0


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
    with _tracked(args.stage, cfg, args, {"out": args.out}) as rec:
        res = spread(runs, SEED_KEYS)
        atomic_write_json(args.out, res)
        log.info("seed-spread: runs %s -> %s", res["runs"], args.out)
        _finish(rec, None, args)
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


# --------------------------------------------------------------------------- tooling
@command("env-info", "describe the multi-stage Meta-world env: GL backend, scenes, subtasks, tasks",
         arg("--render", default=None, help="also render the default scene to this PNG"), config=False)
def cmd_env_info(args, cfg):
    import mujoco

    from onis import envs
    from onis.envs.objects import SCENES

    print(f"mujoco {mujoco.__version__}, GL backend MUJOCO_GL={os.environ.get('MUJOCO_GL')}")
    for name, layout in SCENES.items():
        print(f"scene {name}: objects {list(layout['objects'])}")
    print(f"subtasks: {sorted(envs.SUBTASKS)}")
    print(f"cameras: {list(envs.CAMERAS)}; state dim {envs.STATE_DIM}, action dim {envs.ACTION_DIM}")
    print("train tasks:", ", ".join(f"{i}={'/'.join(envs.TASKS[i])}" for i in envs.TRAIN_TASK_IDS))
    print("eval tasks: ", ", ".join(f"{i}={'/'.join(envs.TASKS[i])}" for i in envs.EVAL_TASK_IDS))
    print(f"training m: {list(envs.TRAIN_M_VALUES)}; levels (b): {envs.LEVEL_B_RANGES}")
    if args.render:
        import imageio.v2 as imageio

        env = envs.MultiStageMetaWorld(render_size=224)
        env.reset(seed=0)
        imageio.imwrite(args.render, env.render())
        env.close()
        print(f"wrote {args.render}")
    return 0


@command("config", "print the resolved config (YAML) and its hash",
         arg("--params", default="params.yaml"), arg("--profile", default=None),
         arg("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
             help="override a key after the profile (repeatable)"),
         arg("--hash", action="store_true", help="print only the hash"), config=False)
def cmd_config(args, cfg):
    import yaml

    from onis.config import ConfigError, load_config, parse_overrides

    try:
        c = load_config(args.params, profile=args.profile, overrides=parse_overrides(args.overrides))
    except ConfigError as e:
        print(f"onis config: {e}", file=sys.stderr)
        return 2
    if args.hash:
        print(c.hash)
    else:
        print(f"# profile: {c.profile}  hash: {c.hash}")
        print(yaml.safe_dump(c.to_dict(), sort_keys=False), end="")
    return 0


@command("dvc-yaml", "render dvc.yaml from onis/pipeline.py (stdout, --out, or --check)",
         arg("--params", default="params.yaml"), arg("--profile", default=None,
                                                    help="default: the profile named in params.yaml"),
         arg("--out", default=None, help="write here (atomically) instead of stdout"),
         arg("--check", default=None, metavar="PATH", help="exit 1 if PATH differs from the rendering"),
         config=False)
def cmd_dvc_yaml(args, cfg):
    from onis.config import read_params
    from onis.pipeline import Pipeline, render_dvc_yaml
    from onis.utils.io import atomic_write_text

    raw = read_params(args.params)
    profile = args.profile or raw.get("profile")  # not ONIS_PROFILE: dvc.yaml follows the file
    text = render_dvc_yaml(Pipeline.from_params(args.params, profile=profile), raw)
    if args.check:
        cur = open(args.check).read() if os.path.exists(args.check) else ""
        if cur != text:
            print(f"{args.check} is out of date: run `onis dvc-yaml --out {args.check}`", file=sys.stderr)
            return 1
        return 0
    if args.out:
        atomic_write_text(args.out, text)
    else:
        sys.stdout.write(text)
    return 0


@command("sync", "make DVC and Snakemake agree: `dvc commit -f` then `snakemake all --touch`",
         arg("--params", default="params.yaml"),
         arg("--profile", default=None, help="default: the profile named in params.yaml (the one dvc.yaml is for)"),
         arg("--dvc-yaml", default="dvc.yaml", help="checked to be the rendering for the profile"),
         arg("--cores", type=int, default=1), arg("--dry-run", action="store_true", help="print the commands only"),
         arg("--no-dvc", action="store_true", help="only touch Snakemake's outputs"), config=False)
def cmd_sync(args, cfg):
    """After DVC ran (or ``dvc commit -f`` recorded what Snakemake made), DVC has rewritten
    output mtimes and Snakemake would rerun; ``snakemake all --touch`` marks Snakemake's
    outputs up to date.  Both must describe the same profile: dvc.yaml is checked."""
    import shlex
    import subprocess

    from onis.config import read_params
    from onis.pipeline import Pipeline, render_dvc_yaml

    raw = read_params(args.params)
    profile = args.profile or raw.get("profile")
    if not args.no_dvc:
        want = render_dvc_yaml(Pipeline.from_params(args.params, profile=profile), raw)
        have = open(args.dvc_yaml).read() if os.path.exists(args.dvc_yaml) else ""
        if want != have:
            print(f"onis sync: {args.dvc_yaml} is not the rendering for profile {profile!r}; run "
                  f"`onis dvc-yaml --profile {profile} --out {args.dvc_yaml}` first", file=sys.stderr)
            return 2
    bindir = os.path.dirname(sys.executable)
    exe = lambda name: os.path.join(bindir, name) if os.path.exists(os.path.join(bindir, name)) else name  # noqa: E731
    cmds = []
    if not args.no_dvc:
        cmds.append([exe("dvc"), "commit", "-f"])
    cmds.append([exe("snakemake"), "all", "--touch", "--cores", str(args.cores), "--config", f"profile={profile}"])
    env = dict(os.environ)
    env["PATH"] = bindir + os.pathsep + env.get("PATH", "")
    for c in cmds:
        print("+", shlex.join(c), flush=True)
        if not args.dry_run:
            rc = subprocess.call(c, env=env)
            if rc:
                return rc
    if not args.dry_run:   # the outputs now stand for the current params: Snakemake's stamps say so
        Pipeline.from_params(args.params, profile=profile).reset_params_stamps()
    return 0


@command("track-flush", "log the spooled MLflow runs of finished stages now (Snakemake's onsuccess / onerror "
         "run it; `dvc repro` stages start a background flush)",
         arg("--root", default=".", help="the directory holding mlruns/ (default: .)"), config=False)
def cmd_track_flush(args, cfg):
    from onis import tracking

    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    n = tracking.flush(args.root)
    left = tracking.pending(args.root)
    print(f"onis track-flush: {n} run(s) logged to MLflow" + (f", {len(left)} left in the spool" if left else ""))
    return 1 if left else 0


# --------------------------------------------------------------------------- main
def build_parser() -> argparse.ArgumentParser:
    from onis import __version__

    p = argparse.ArgumentParser(prog="onis", description="OnIS pipeline stages and tools "
                                "(see README.md; stages are defined in onis/pipeline.py)")
    p.add_argument("--version", action="version", version=f"onis {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for c in COMMANDS.values():
        sp = sub.add_parser(c.name, help=c.help, description=c.help)
        if c.config:
            g = sp.add_argument_group("common stage options")
            g.add_argument("--params", default="params.yaml", help="parameter file (default: params.yaml)")
            g.add_argument("--profile", default=None,
                           help="profile (default: $ONIS_PROFILE, else params.yaml's `profile`)")
            g.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                           help="override a params.yaml key after the profile (YAML value; repeatable), "
                                "validated like the file and part of the params hash, e.g. --set skills.seed=1")
            g.add_argument("--threads", type=int, default=1, help="CPU threads (default: 1)")
            g.add_argument("--log", default=None, help="also write the log to this file")
            g.add_argument("--stage", default=None, help="the pipeline stage this runs as (MLflow run name; "
                                                         f"default: {c.stage or c.name.replace('-', '_')})")
            g.add_argument("-v", "--verbose", action="store_true")
        for flags, kw in c.args:
            sp.add_argument(*flags, **kw)
        sp.set_defaults(_cmd=c)
    return p


def _load_command_modules() -> None:
    for mod in COMMAND_MODULES:
        importlib.import_module(mod)


def main(argv: list[str] | None = None) -> int:
    _load_command_modules()
    args = build_parser().parse_args(argv)
    c: _Command = args._cmd
    cfg = None
    if c.config:
        if args.threads < 1:
            raise SystemExit("onis: --threads must be >= 1")
        set_threads(args.threads)
        os.environ.setdefault("MUJOCO_GL", "egl")
        os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")
        setup_logging(args.log, args.verbose)
        if args.stage is None:
            args.stage = c.stage or c.name.replace("-", "_")
        from onis.config import ConfigError, load_config, parse_overrides

        try:
            cfg = load_config(args.params, profile=args.profile, overrides=parse_overrides(args.overrides))
        except ConfigError as e:
            log.error("%s", e)
            print(f"onis {c.name}: {e}", file=sys.stderr)
            return 2
        log.info("onis %s: profile=%s params_hash=%s threads=%d%s", c.name, cfg.profile, cfg.hash[:12], args.threads,
                 f" overrides={args.overrides}" if args.overrides else "")
    else:
        logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    from onis.utils.errors import BadInput, ModelNotTrained

    try:
        check_input_files(args)
        if cfg is not None:
            from onis.utils import device

            device.use(cfg.device or "auto")
        rc = c.func(args, cfg)
    except (BadInput, ModelNotTrained) as e:   # the user's input: a message, no traceback
        log.error("%s", e)
        print(f"onis {c.name}: {e}", file=sys.stderr)
        return 2
    except Exception:
        log.exception("onis %s failed", c.name)
        return 1
    return int(rc or 0)


def check_input_files(args) -> None:
    """Every existing HDF5 path among a command's arguments, except its outputs (the flags of
    the pipeline stages' outputs), must be an onis HDF5 file (``onis.utils.errors.check_h5``):
    a truncated or foreign file stops the command before it reads anything, naming the file."""
    from onis.pipeline import output_flags
    from onis.utils.errors import check_h5

    outs = output_flags()
    for name, v in vars(args).items():
        if name.startswith("_") or name in outs:
            continue
        for p in (v if isinstance(v, (list, tuple)) else [v]):
            if isinstance(p, str) and p.endswith((".h5", ".hdf5")) and os.path.exists(p):
                check_h5(p)


if __name__ == "__main__":  # python -m onis.cli
    sys.exit(main())
