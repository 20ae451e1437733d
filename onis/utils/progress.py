"""Progress bars of long loops (tqdm), one rule for every stage: redrawn at most every 2 s;
``enabled=False`` or ``ONIS_NO_PROGRESS=1`` hides them; ``disable=None`` shows one only where
stderr is a terminal (tqdm's rule)."""
from __future__ import annotations

import os


def progress(it=None, enabled: bool = True, **kw):
    """``tqdm(it, **kw)`` with the project's defaults (a no-op bar when hidden)."""
    from tqdm.auto import tqdm

    kw.setdefault("mininterval", 2.0)
    kw.setdefault("dynamic_ncols", True)
    if not enabled or os.environ.get("ONIS_NO_PROGRESS") == "1":
        kw["disable"] = True
    return tqdm(it, **kw)
