"""Atomic file writes: write a temporary file in the same directory, fsync, os.replace.

A reader (or a crashed job's rerun) never sees a half-written output: either the old
file, or the complete new one.  ``atomic_path`` yields a temporary path for writers that
need a file name (h5py, matplotlib, imageio)::

    with atomic_path("results/data/cfg0.h5") as tmp:
        with h5py.File(tmp, "w") as f:
            ...
    # now results/data/cfg0.h5 exists; on an exception the temp file is removed

The temporary file has the final file's own name, inside a fresh hidden directory next
to it (``results/data/.cfg0.h5.tmp-XXXX/cfg0.h5``): writers that record their file name
in the file write the final name, not a random one.  ``torch.save`` does (the zip
archive's root folder is the file's stem), so a checkpoint written through
``atomic_path`` is byte-identical when its stage is rerun (docs/pipeline.md, "Determinism").
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any, Iterator

import yaml


def _fsync_dir(d: Path) -> None:
    try:
        fd = os.open(d, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _fsync_file(path: str | os.PathLike) -> None:
    with open(path, "rb") as f:
        os.fsync(f.fileno())


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, mode: int = 0o644) -> Iterator[str]:
    """Yield a temp path next to ``path``; on success fsync and rename it over ``path``.

    The temp path is ``<dir>/.<name>.tmp-XXXX/<name>``: the same name (and suffix, for
    libraries that look at extensions) as ``path``, in a hidden directory of its own, removed
    afterwards.  Parent directories are created.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmpdir = tempfile.mkdtemp(dir=path.parent, prefix=f".{path.name}.tmp-")
    tmp = os.path.join(tmpdir, path.name)  # the writer creates it (h5py "w" / "x" modes)
    try:
        yield tmp
        if not os.path.exists(tmp):
            raise FileNotFoundError(f"atomic_path: the writer did not create {tmp} for {path}")
        _fsync_file(tmp)
        os.chmod(tmp, mode)
        os.replace(tmp, path)
        _fsync_dir(path.parent)
    finally:
        shutil.rmtree(tmpdir, ignore_errors=True)


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_json(path: str | os.PathLike, obj: Any, indent: int = 2) -> None:
    atomic_write_text(path, json.dumps(obj, indent=indent, sort_keys=True, default=_json_default) + "\n")


def atomic_write_yaml(path: str | os.PathLike, obj: Any) -> None:
    atomic_write_text(path, yaml.safe_dump(obj, sort_keys=False))


def _json_default(o: Any) -> Any:
    # numpy scalars / arrays without importing numpy eagerly
    if hasattr(o, "tolist"):
        return o.tolist()
    if hasattr(o, "item"):
        return o.item()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def read_json(path: str | os.PathLike) -> Any:
    with open(path) as f:
        return json.load(f)


def file_sha256(path: str | os.PathLike, bufsize: int = 1 << 22) -> str:
    """sha256 hex digest of a file, read in chunks."""
    import hashlib

    h = hashlib.sha256()
    with open(path, "rb") as f:
        while True:
            b = f.read(bufsize)
            if not b:
                break
            h.update(b)
    return h.hexdigest()
