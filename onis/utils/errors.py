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
