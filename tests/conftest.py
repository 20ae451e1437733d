"""Shared test helpers: repo paths, a Snakemake-ready environment, repo copies, fakes."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
VENV_BIN = Path(sys.executable).parent


def tool(name: str) -> str:
    """The console script next to the running interpreter (the venv), else PATH."""
    p = VENV_BIN / name
    return str(p) if p.exists() else (shutil.which(name) or name)


def sm_env(tmp: Path, **extra) -> dict:
    """Environment for subprocesses: venv first on PATH, writable XDG cache, no telemetry."""
    env = dict(os.environ)
    env["PATH"] = f"{VENV_BIN}{os.pathsep}{env.get('PATH', '')}"
    env["XDG_CACHE_HOME"] = str(tmp / "xdg-cache")
    env.setdefault("MUJOCO_GL", "egl")
    env["MLFLOW_DISABLE_TELEMETRY"] = "true"
    env.pop("ONIS_PROFILE", None)
    env.pop("MLFLOW_TRACKING_URI", None)
    env.update({k: str(v) for k, v in extra.items()})
    return env


def repo_files(root: Path = ROOT) -> list[str]:
    """Files git would track (tracked + untracked, not ignored)."""
    out = subprocess.run(["git", "ls-files", "-co", "--exclude-standard", "-z"], cwd=root,
                         capture_output=True, check=True)
    return [f for f in out.stdout.decode().split("\0") if f]


def copy_repo(dst: Path, root: Path = ROOT) -> Path:
    """Copy the working tree (without ignored outputs, .venv, .git) to ``dst``."""
    dst.mkdir(parents=True, exist_ok=True)
    for rel in repo_files(root):
        src = root / rel
        if not src.exists() and not src.is_symlink():
            continue
        target = dst / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        if src.is_symlink():
            target.symlink_to(os.readlink(src))
        else:
            shutil.copy2(src, target)
    return dst


def run(cmd: list[str], cwd: Path, env: dict, timeout: int = 600, check: bool = True) -> subprocess.CompletedProcess:
    p = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    if check and p.returncode != 0:
        raise AssertionError(f"{' '.join(cmd)} failed ({p.returncode}):\n{p.stdout[-6000:]}\n{p.stderr[-6000:]}")
    return p


def write_fake_demos(path: Path, n_demos: int = 2, K: int = 4, T: int = 40, stride: int = 4, size: int = 16) -> None:
    """An HDF5 file in the eval-demos layout the report reads (frames encode their step)."""
    import h5py
    import numpy as np

    names = ["slide puck", "close drawer", "push button", "open door"][:K]
    with h5py.File(path, "w") as f:
        g = f.create_group("data")
        for i in range(n_demos):
            d = g.create_group(f"demo_{i}")
            steps = np.arange(0, T, stride)
            frames = np.zeros((len(steps), size, size, 3), np.uint8)
            frames[:, 0, 0, 0] = steps  # pixel (0,0,R) = step index
            d.create_dataset("obs/frames", data=frames)
            d["frame_index"] = steps.astype(np.int32)
            d["subtask_ids"] = np.repeat(np.arange(K), T // K).astype(np.int8)
            d.attrs["task_id"] = 10 + i
            d.attrs["subtasks"] = json.dumps(names)


FAKE_STATS = {
    "configs": [
        {"config_id": 0, "m": -0.3, "episodes": 16, "steps": 8000, "frames": 800, "expert_success": 0.9375,
         "full_success": 0.875},
        {"config_id": 6, "m": 0.0, "episodes": 16, "steps": 7000, "frames": 700, "expert_success": 1.0,
         "full_success": 1.0},
    ],
    "annotated": {"files": 1, "episodes": 4, "steps": 2000, "frames": 200, "expert_success": 1.0,
                  "full_success": 1.0, "task_ids": [0, 1], "m_values": [0.0]},
    "eval_demos": None,
    "total": {"files": 3, "episodes": 36, "steps": 17000, "frames": 1700, "expert_success": 0.97,
              "full_success": 0.94},
}


@pytest.fixture
def no_mlflow(monkeypatch):
    monkeypatch.setenv("ONIS_MLFLOW", "0")


@pytest.fixture(scope="session")
def tiny_run(tmp_path_factory):
    """A copy of the repo after `snakemake -j2 all --config profile=tiny`: ONE run per
    session, shared by tests/test_e2e_tiny.py and tests/test_determinism.py.

    ``ONIS_TINY_RUN=<dir>``: reuse that finished run (a repo copy after the same command)
    instead of making one; nothing is run in it, and its code (``<dir>/onis``) is what the
    tests run."""
    reuse = os.environ.get("ONIS_TINY_RUN")
    tmp = tmp_path_factory.mktemp("e2e")
    repo = Path(reuse).resolve() if reuse else copy_repo(tmp / "repo")
    env = sm_env(tmp, PYTHONPATH=repo)  # the copy's code, not the checkout's
    if reuse:
        return repo, env, None
    p = run([tool("snakemake"), "-j2", "all", "--config", "profile=tiny"], cwd=repo, env=env, timeout=3600)
    return repo, env, p


def transfer_config(seed: int = 0, log_every: int = 50, **overrides):
    """Algorithm 1's config from params.yaml's base (paper) values with dotted overrides,
    e.g. ``transfer_config(**{"skill_transfer.steps": 3})`` or the short form
    ``transfer_config(steps=3, batch_size=16)`` for ``skill_transfer.*`` keys."""
    from onis.config import load_config
    from onis.dynamics.train import TransferConfig

    over = {k if "." in k else f"skill_transfer.{k}": v for k, v in overrides.items()}
    return TransferConfig.from_config(load_config(ROOT / "params.yaml", "paper", overrides=over), seed=seed,
                                      log_every=log_every)
