"""Figures (matplotlib, Agg backend), written atomically."""

from __future__ import annotations

import json
import os
from typing import Sequence

import numpy as np


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: str) -> str:
    from onis.utils.io import atomic_path

    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=120, bbox_inches="tight", format="png")
    _plt().close(fig)
    return path


def _attr_list(v) -> list:
    if isinstance(v, bytes):
        v = v.decode()
    if isinstance(v, str):
        return list(json.loads(v))
    return [x.decode() if isinstance(x, bytes) else str(x) for x in v]


def stage_frames(h5_path: str, demo: str | None = None):
    """Frames of one demo at its subtask boundaries.

    Reads ``/data/demo_N/obs/frames`` (F,H,W,3), ``frame_index`` (F,), ``subtask_ids``
    (T,) and attrs ``task_id``, ``subtasks``.  Returns ``(demo_name, attrs, panels)``
    with panels ``[(title, frame)]``: the first frame, then for each stage the frame
    nearest the step where that stage ends (the subtask id changes, or the last step).
    Picks the first demo with the most subtasks unless ``demo`` is given.
    """
    import h5py

    with h5py.File(h5_path, "r") as f:
        demos = sorted(f["data"].keys(), key=lambda s: (len(s), s))
        if not demos:
            raise ValueError(f"{h5_path}: no demos under /data")
        if demo is None:
            demo = max(demos, key=lambda d: (len(_attr_list(f["data"][d].attrs.get("subtasks", "[]"))), -demos.index(d)))
        g = f["data"][demo]
        frames = g["obs"]["frames"]
        findex = np.asarray(g["frame_index"][()])
        sids = np.asarray(g["subtask_ids"][()])
        subtasks = _attr_list(g.attrs.get("subtasks", "[]"))
        attrs = {"task_id": int(g.attrs.get("task_id", -1)), "subtasks": subtasks}
        ends = [int(i) for i in np.flatnonzero(np.diff(sids) != 0)] + [len(sids) - 1]
        panels = [("start", frames[0])]
        for k, step in enumerate(ends):
            j = int(np.argmin(np.abs(findex - step)))
            name = subtasks[k] if k < len(subtasks) else f"stage {k}"
            panels.append((f"{k + 1}. {name}", frames[j]))
        panels = [(t, np.asarray(fr)) for t, fr in panels]
    return demo, attrs, panels


def multistage_task_figure(h5_path: str, out_path: str) -> str:
    plt = _plt()
    demo, attrs, panels = stage_frames(h5_path)
    fig, axes = plt.subplots(1, len(panels), figsize=(2.4 * len(panels), 2.8))
    axes = np.atleast_1d(axes)
    for ax, (title, frame) in zip(axes, panels):
        ax.imshow(frame)
        ax.set_title(title, fontsize=9)
        ax.axis("off")
    fig.suptitle(f"Multi-stage task {attrs['task_id']} ({demo}): frames at the end of each subtask", fontsize=10)
    return _save(fig, out_path)


def expert_success_figure(rows: Sequence[dict], out_path: str, profile: str = "") -> str:
    plt = _plt()
    ms = [r["m"] for r in rows]
    x = np.arange(len(rows))
    fig, ax = plt.subplots(figsize=(max(4.0, 0.55 * len(rows) + 1.5), 3.0))
    w = 0.4
    ax.bar(x - w / 2, [100 * float(r.get("expert_success", np.nan)) for r in rows], w, label="subtask success")
    ax.bar(x + w / 2, [100 * float(r.get("full_success", np.nan)) for r in rows], w, label="full completion")
    ax.set_xticks(x, [f"{m:+.2f}" for m in ms], rotation=45, fontsize=8)
    ax.set_xlabel("dynamics config m (b = 0)")
    ax.set_ylabel("expert success (%)")
    ax.set_ylim(0, 105)
    ax.legend(fontsize=8, loc="lower right")
    ax.set_title(f"Expert success per training dynamics config{f' (profile {profile})' if profile else ''}",
                 fontsize=10)
    return _save(fig, out_path)


def ensure_dir(d: str) -> None:
    os.makedirs(d, exist_ok=True)
