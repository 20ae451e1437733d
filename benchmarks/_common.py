"""What the benchmarks share: their result file (``--out``), written atomically with the command,
the git commit (:func:`onis.utils.gitinfo.git_commit`) and the date beside the numbers."""
from __future__ import annotations

import datetime as dt
import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def write_result(out: str | None, name: str, result: dict, argv=None) -> None:
    """Write ``{"benchmark", "argv", "git_commit", "date", "result"}`` to ``out`` (nothing if None)."""
    if not out:
        return
    from onis.utils.gitinfo import git_commit
    from onis.utils.io import atomic_write_json

    argv = list(sys.argv[1:] if argv is None else argv)
    atomic_write_json(out, {"benchmark": name, "argv": [f"benchmarks/{name}.py", *argv],
                            "git_commit": git_commit(str(ROOT)),
                            "date": dt.datetime.now(dt.timezone.utc).strftime("%Y-%m-%d"), "result": result})
    print(f"{name}: wrote {os.path.abspath(out)}", flush=True)
