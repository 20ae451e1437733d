"""``onis`` command line: one subcommand per pipeline stage, plus tooling.

The subcommands live in one module per group (:data:`COMMAND_MODULES`: data, clip, skills,
evaluate, baselines, report, tools), each registering its functions with
``onis.cli.base.command``; :func:`main` imports them, parses the arguments, loads the
validated config of a stage command and runs it.  To add a subcommand: write its function
with ``@command`` in the module of its group (or a new module listed in ``COMMAND_MODULES``).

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

from onis.cli.base import COMMANDS, INPUTS, Command, arg, command, inputs, log, set_threads, setup_logging

__all__ = ["COMMANDS", "COMMAND_MODULES", "INPUTS", "arg", "build_parser", "check_input_files", "command", "inputs",
           "load_command_modules", "main"]

# the modules that register subcommands with @command when imported
COMMAND_MODULES: tuple[str, ...] = ("onis.cli.data", "onis.cli.clip", "onis.cli.skills", "onis.cli.evaluate",
                                    "onis.cli.baselines", "onis.cli.report", "onis.cli.tools")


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
            g.add_argument("--provenance", default=None, help="on success, write the job's provenance record here "
                           "(the code and params hashes of --stage; onis/utils/provenance.py)")
            g.add_argument("-v", "--verbose", action="store_true")
        for flags, kw in c.args:
            sp.add_argument(*flags, **kw)
        sp.set_defaults(_cmd=c)
    return p


def load_command_modules() -> None:
    """Import every module of :data:`COMMAND_MODULES` (each registers its subcommands)."""
    for mod in COMMAND_MODULES:
        importlib.import_module(mod)


def main(argv: list[str] | None = None) -> int:
    load_command_modules()
    args = build_parser().parse_args(argv)
    c: Command = args._cmd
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
