"""The named inputs of a stage command, as one bundle: what ``onis.pipeline.Stage.inputs``
names, the CLI parses (``--index``, ``--emb``, ``--labels-s-onis``, ...; ``onis.cli.base.INPUTS``)
and every stage function receives as ``inputs``."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable


@dataclass
class Inputs:
    """The named inputs of a stage command (``onis.cli.base.INPUTS``), as one bundle."""

    index: str | None = None
    backbone: str | None = None
    emb: dict | None = None          # key: "cfg<c>" | "annotated" | "eval_demos" | "val_demos" -> path
    s_onis: str | None = None
    u_onis: str | None = None
    labels: dict | None = None       # encoder -> path (--labels-<enc>)
    decoders: dict | None = None     # encoder -> path (--decoder-<enc>)
    transfer: dict | None = None     # encoder -> path (--transfer-<enc>)
    baselines: dict | None = None    # baseline -> path (--checkpoint of --baseline)


def emb_files(paths: Iterable[str]) -> dict:
    """{emb_key: path} of frame-embedding files, keyed by what each file says it embeds (its
    ``kind`` and ``config_id`` attributes, written by ``onis embed-frames``)."""
    import h5py

    out: dict = {}
    for p in paths:
        with h5py.File(p, "r") as f:
            key = emb_key(str(f.attrs["kind"]), int(f.attrs["config_id"]))
        if key in out:
            raise ValueError(f"--emb: {p} and {out[key]} both embed {key}")
        out[key] = p
    return out


def stage_inputs(args) -> Inputs:
    """The named inputs of a parsed stage command (absent flags: None / empty)."""
    from onis.constants import ENCODERS

    g = lambda k: getattr(args, k, None)  # noqa: E731
    inp = Inputs(index=g("index"), backbone=g("backbone"), emb=emb_files(g("emb") or ()), s_onis=g("s_onis"),
                 u_onis=g("u_onis"), labels={}, decoders={}, transfer={}, baselines={})
    for e in ENCODERS:
        for kind, d in (("labels", inp.labels), ("decoder", inp.decoders), ("transfer", inp.transfer)):
            if g(f"{kind}_{e}"):
                d[e] = g(f"{kind}_{e}")
    if g("checkpoint"):
        inp.baselines[args.baseline] = args.checkpoint
    return inp


def emb_key(kind: str, config_id: int) -> str:
    return f"cfg{config_id}" if kind == "train" else kind
