"""Which code made an artifact: one small record per stage job, checked by the report.

Every stage command run with ``--provenance PATH`` (``onis.pipeline`` renders
``results/provenance/<stage>.json``, ``.../<stage>/cfg<N>.json`` for a per-config stage)
writes, when it succeeds, ``{"stage", "code", "params", "commit", "finished"}``:

* ``code``: :func:`code_hash` of the stage's declared code dependencies (``Stage.code``, the
  paths DVC tracks), read when the job ran;
* ``params``: the hash of the params sections the stage reads (its params stamp);
* ``commit``: the git commit of the checkout (``-dirty`` when tracked sources differed).

The records are small and git-tracked, committed with the tables they vouch for.  The report
(:func:`onis.pipeline.Pipeline.provenance`) recomputes both hashes for every job upstream of
it and names each job whose record is missing or differs (``stale``): tables.md says so in
its header, metrics.json in its ``provenance`` block.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import os
from typing import Iterable

from onis.utils.io import atomic_write_json, read_json

STATUSES = ("current", "stale_code", "stale_params", "missing")


def _files(paths: Iterable[str], root: str) -> list[str]:
    out = []
    for p in paths:
        full = os.path.join(root, p)
        if os.path.isdir(full):
            for d, dirs, files in os.walk(full):
                dirs[:] = sorted(x for x in dirs if x != "__pycache__")
                out += [os.path.relpath(os.path.join(d, f), root) for f in files if not f.endswith((".pyc", ".pyo"))]
        elif os.path.isfile(full):
            out.append(os.path.relpath(full, root))
    return sorted(set(out))


def code_hash(paths: Iterable[str], root: str = ".") -> str:
    """sha256 (16 hex) over the relative path and bytes of every file under ``paths`` (files or
    directories, relative to ``root``; ``__pycache__`` skipped), in sorted order."""
    h = hashlib.sha256()
    for rel in _files(paths, root):
        h.update(rel.replace(os.sep, "/").encode() + b"\0")
        with open(os.path.join(root, rel), "rb") as f:
            h.update(f.read())
        h.update(b"\0")
    return h.hexdigest()[:16]


def write_record(path: str, stage: str, code: str, params: str, commit: str) -> dict:
    rec = {"stage": stage, "code": code, "params": params, "commit": commit,
           "finished": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")}
    atomic_write_json(path, rec)
    return rec


def read_record(path: str) -> dict | None:
    """The record at ``path``; None when absent or unreadable."""
    try:
        rec = read_json(path)
    except (OSError, ValueError):
        return None
    return rec if isinstance(rec, dict) else None


def status(record: dict | None, code: str, params: str) -> str:
    """One of :data:`STATUSES`: the record against the current code and params hashes."""
    if record is None:
        return "missing"
    if record.get("code") != code:
        return "stale_code"
    if record.get("params") != params:
        return "stale_params"
    return "current"


def summary(jobs: dict) -> dict:
    """``jobs``: {job: {"status", "commit"}} -> the metrics.json block: the commits that made
    the current artifacts, and the jobs per non-current status."""
    commits = sorted({j["commit"] for j in jobs.values() if j["status"] == "current" and j.get("commit")})
    out = {"jobs": len(jobs), "current": sum(j["status"] == "current" for j in jobs.values()), "commits": commits}
    for s in STATUSES[1:]:
        out[s] = sorted(k for k, j in jobs.items() if j["status"] == s)
    return out
