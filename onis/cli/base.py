"""The pieces every ``onis`` subcommand module uses: the registry (``@command``, ``arg``),
the named inputs of the stage commands (:data:`INPUTS`, :func:`inputs`), and running a
stage command (:func:`run_stage`: its inputs bundle, MLflow tracking, the log, the metrics).

Each subcommand is one function registered with ``@command(name, help, *args)``; the
function gets ``(args, cfg)`` (``cfg`` is the validated :class:`onis.config.Config` when
the command declares ``config=True``, else ``None``) and returns an exit code (or None).
Stage commands share ``--params``, ``--profile``, ``--threads``, ``--log``, ``--stage`` and
``--set`` (:func:`onis.cli.build_parser`); their inputs are named flags (:data:`INPUTS`, the
names of ``onis.pipeline.Stage.inputs``) and their outputs too (``--out``, ``--metrics``).
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import os
import sys
from dataclasses import dataclass
from typing import Any, Callable

from onis.constants import ENCODERS

log = logging.getLogger("onis")

THREAD_VARS = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMEXPR_NUM_THREADS",
               "VECLIB_MAXIMUM_THREADS")


@dataclass
class Command:
    name: str
    help: str
    func: Callable[[argparse.Namespace, Any], int | None]
    args: tuple
    config: bool
    stage: str | None


COMMANDS: dict[str, Command] = {}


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
        COMMANDS[name] = Command(name, help, func, args, config, stage)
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


@contextlib.contextmanager
def tracked(stage: str, cfg, args, tags: dict | None = None):
    """The stage's MLflow run, and its clock (:mod:`onis.utils.timing`): where its time went is
    logged as ``stage time: {...}`` and sent to MLflow as ``time_<part>_s``."""
    from onis import tracking
    from onis.utils import timing

    over = {"overrides": " ".join(getattr(args, "overrides", None) or [])} if getattr(args, "overrides", None) else {}
    with tracking.run(stage, cfg, tags={"command": " ".join(sys.argv[1:])[:5000], **over, **(tags or {})}) as rec, \
            timing.stage_clock() as clock:
        yield rec
        split = clock.summary()
        log.info("%s: %s", stage, timing.log_line(split))
        rec.log_metrics({f"time_{k}_s": v for k, v in split.items()})
    if getattr(args, "provenance", None):
        write_provenance(args.provenance, stage, cfg)


def write_provenance(path: str, stage: str, cfg) -> None:
    """The job's provenance record (:mod:`onis.utils.provenance`): the code and params hashes of
    pipeline stage ``stage`` now, and the commit."""
    from onis.pipeline import stage as find_stage
    from onis.utils import provenance
    from onis.utils.gitinfo import git_commit

    try:
        st = find_stage(stage)
    except KeyError:
        log.warning("--provenance: %s is no pipeline stage; no record written", stage)
        return
    provenance.write_record(path, stage, provenance.code_hash(st.code), cfg.section_hash(st.params), git_commit())


# --------------------------------------------------------------------------- named inputs
# every input flag of a stage command, once: onis.pipeline renders Stage.inputs {name: path(s)}
# as --<name> PATH...; the command reads them into an onis.stage_io.Inputs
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
       for kind, h in _ENC_ARTIFACTS.items() for e in ENCODERS},
    "checkpoint": arg("--checkpoint", default=None, help="baseline checkpoint, e.g. results/baselines/bcz.pt"),
}


# the encoder of an OnIS stage, shared by the skills and evaluation commands
ENCODER = arg("--encoder", required=True, choices=ENCODERS, help="skill sequence encoder")


def inputs(*names: str) -> tuple:
    """The argument specs of the named inputs ``names`` (for ``@command``)."""
    return tuple(INPUTS[n] for n in names)


def run_stage(args, cfg, fn, *fn_args) -> int:
    """A stage command: ``fn(cfg, *fn_args, inputs, args.out, args.threads, rec)`` with the
    named inputs (``onis.stage_io.stage_inputs``), tracked as stage ``args.stage``."""
    from onis.stage_io import stage_inputs

    inputs = stage_inputs(args)
    stage = args.stage
    with tracked(stage, cfg, args, {"out": args.out}) as rec:
        stats = fn(cfg, *fn_args, inputs, args.out, args.threads, rec)
        log.info("%s: wrote %s: %s", stage, args.out, short(stats or {}))
        rec.log_artifact(args.out) if args.out.endswith(".json") else None
        finish(rec, stats, args)
    return 0


def finish(rec, stats: dict | None, args) -> None:
    if stats:
        rec.log_metrics(flat_numbers(stats))
    if getattr(args, "log", None):
        for h in logging.getLogger().handlers:
            h.flush()
        rec.log_artifact(args.log, "logs")


def flat_numbers(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(flat_numbers(v, f"{prefix}{k}."))
        elif isinstance(v, (int, float)) and not isinstance(v, bool):
            out[f"{prefix}{k}"] = v
    return out


def short(d: dict, n: int = 400) -> str:
    s = repr({k: v for k, v in d.items() if not isinstance(v, (list, dict))})
    return s if len(s) <= n else s[:n] + "..."


