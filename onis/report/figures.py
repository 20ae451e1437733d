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


# one colour per method in every figure (the tables' column names; onis.constants.method_name)
METHOD_COLORS: dict[str, str] = {
    "S-OnIS": "#d62728", "S-OnIS w/ VQ": "#ff9896", "S-OnIS w/ fine-tune": "#e6550d", "U-OnIS": "#1f77b4",
    "BC-Z": "#2ca02c", "V-DT": "#9467bd", "L-DT": "#8c564b", "Multi-DT": "#e377c2", "V-SPiRL": "#7f7f7f",
    "L-SPiRL": "#bcbd22"}
_OTHER_COLORS = ("#17becf", "#393b79", "#637939", "#8c6d31", "#843c39", "#7b4173", "#3182bd", "#31a354")


def method_color(name: str) -> str:
    """The fixed colour of a method (others: a stable colour from the name)."""
    if name in METHOD_COLORS:
        return METHOD_COLORS[name]
    import zlib

    return _OTHER_COLORS[zlib.crc32(name.encode()) % len(_OTHER_COLORS)]


def interval_points(ax, x, cells, color: str, label: str | None = None, marker: str = "o", line: bool = True):
    """Ours: ``cells`` ({"score", "ci": [lo, hi]} fractions, or None) at ``x`` as points with 95%
    error bars (percent), joined by a line."""
    xs, ys, lo, hi = [], [], [], []
    for xi, c in zip(x, cells):
        if c is None or c.get("score") is None or not np.isfinite(c["score"]):
            continue
        ci = c.get("ci") or [c["score"], c["score"]]
        xs.append(xi)
        ys.append(100 * c["score"])
        lo.append(100 * (c["score"] - ci[0]))
        hi.append(100 * (ci[1] - c["score"]))
    if xs:
        ax.errorbar(xs, ys, yerr=[lo, hi], color=color, marker=marker, ms=4, lw=1.2 if line else 0, capsize=2,
                    elinewidth=0.9, label=label, ls="-" if line else "none")


def paper_points(ax, x, values, color: str) -> None:
    """The paper's numbers (percent, None: none) as hollow diamonds of the method's colour."""
    pts = [(xi, v) for xi, v in zip(x, values) if v is not None]
    if pts:
        ax.scatter(*zip(*pts), marker="D", s=22, facecolors="none", edgecolors=color, linewidths=1.0, zorder=3)


def legend_outside(fig, labels_colors: Sequence[tuple[str, str]], paper: bool = True) -> None:
    """One legend for the whole figure, right of the panels: a line per method, and the paper's marker."""
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], color=c, marker="o", ms=4, label=lab) for lab, c in labels_colors]
    if paper:
        handles.append(Line2D([], [], color="0.3", marker="D", ms=5, mfc="none", ls="none", label="paper"))
    fig.legend(handles=handles, loc="center left", bbox_to_anchor=(1.0, 0.5), fontsize=8, frameon=False)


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
