"""Errors every layer may raise (lowest layer: no onis imports)."""
from __future__ import annotations

import os


class ModelNotTrained(FileNotFoundError):
    """A model or artifact a command needs does not exist yet."""


def need(path: str | None, what: str) -> str:
    """``path`` if it exists, else :class:`ModelNotTrained` naming ``what`` and the cure."""
    if not path or not os.path.exists(path):
        raise ModelNotTrained(f"{what} not found ({path!r}): train it first, e.g. `snakemake -j2 all` "
                              f"(or the stage that writes it, see dvc.yaml)")
    return path


class BadInput(ValueError):
    """A user-given input (file, instruction, video, value) cannot be used; the message says
    which and why.  The CLI prints it and exits 2, without a traceback."""


# the onis HDF5 layouts: how a file shows which one it is (data: onis.data.schema; embeddings:
# onis.clip.embed; the domain CLIP corpus: onis.clip.domain; skill labels: onis.skills.labels)
_H5_LAYOUTS = (
    ("a dataset", lambda f: "schema_version" in f.attrs),
    ("CLIP embeddings", lambda f: "schema" in f.attrs),
    ("the domain CLIP corpus", lambda f: f.attrs.get("kind") == "domain_corpus"),
    ("skill labels", lambda f: "skill_set" in f and "data" in f),
)


def check_h5(path: str) -> str:
    """Which onis HDF5 layout ``path`` holds; :class:`BadInput` naming the file when it is
    missing, not HDF5 (truncated, another format) or an HDF5 file of no onis layout."""
    import h5py

    if not os.path.exists(path):
        raise ModelNotTrained(f"{path}: no such file (run the stage that writes it, see dvc.yaml)")
    if not h5py.is_hdf5(path):
        raise BadInput(f"{path}: not an HDF5 file (another format, or truncated before its superblock)")
    try:
        with h5py.File(path, "r") as f:
            for name, test in _H5_LAYOUTS:
                if test(f):
                    return name
    except OSError as e:
        raise BadInput(f"{path}: unreadable HDF5 file (truncated or damaged: {e})") from None
    raise BadInput(f"{path}: an HDF5 file of no onis layout (none of: {', '.join(n for n, _ in _H5_LAYOUTS)})")
