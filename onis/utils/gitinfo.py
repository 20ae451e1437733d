"""Git/commit information recorded with every result (MLflow tags, tables.md header)."""

from __future__ import annotations

import os
import subprocess
from functools import lru_cache


def _git(*args: str, cwd: str | None = None) -> str | None:
    try:
        out = subprocess.run(["git", *args], cwd=cwd or os.getcwd(), capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() if out.returncode == 0 else None


@lru_cache(maxsize=8)
def git_info(cwd: str | None = None) -> dict:
    """``{"commit": sha or "unknown", "short": ..., "dirty": bool | None, "branch": ...}``."""
    commit = _git("rev-parse", "HEAD", cwd=cwd)
    # "dirty" = the sources differ from the commit; the pipeline's own git-tracked outputs
    # (results/, paper_figures/, dvc.lock) are rewritten by every run and do not count
    status = _git("status", "--porcelain", "--untracked-files=no", "--", ".", ":(exclude)results",
                  ":(exclude)paper_figures", ":(exclude)dvc.lock", cwd=cwd)
    branch = _git("rev-parse", "--abbrev-ref", "HEAD", cwd=cwd)
    return {
        "commit": commit or "unknown",
        "short": commit[:10] if commit else "unknown",
        "dirty": None if status is None else bool(status),
        "branch": branch or "unknown",
    }


def git_commit(cwd: str | None = None) -> str:
    """Commit sha with a ``-dirty`` suffix when tracked files changed; ``unknown`` outside git."""
    info = git_info(cwd)
    return info["commit"] + ("-dirty" if info["dirty"] and info["commit"] != "unknown" else "")
