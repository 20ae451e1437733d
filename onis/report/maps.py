"""``fig:an1`` / ``fig:tsne-feat-appendix``: t-SNE maps of the semantic space, from the
``embedding_maps`` artifacts -- the main run's (Demo. and OnIS) and the ablation variant
``no_h``'s (OnIS wo/h: the same episodes, pi_tr without the dynamics embedding).

Per task, the dataset's skill points, the demonstration's, the OnIS rollout's and the OnIS wo/h
rollout's are projected together with scikit-learn's t-SNE (cosine metric, PCA init, seeded);
``paper_figures/tsne_maps.png`` draws the skills as rhombuses coloured by subtask and the three
paths in time order.  A path that follows the demonstration's through the skill clusters is a
rollout that performs the demonstrated skills in order.
"""
from __future__ import annotations

import json
import os
from typing import Sequence

import numpy as np

KIND = "embedding_maps"
SEED = 0
# skill clusters in colours the three paths (black, blue, red) do not use
_SKILL_COLOURS = ("#2ca02c", "#ff7f0e", "#8c564b", "#17becf", "#bcbd22", "#9467bd", "#e377c2", "#7f7f7f")


def is_maps(path: str) -> bool:
    with open(path) as f:
        return json.load(f).get("kind") == KIND


def _load(path: str) -> dict:
    with open(path) as f:
        return json.load(f)


def tsne(points: np.ndarray, seed: int = SEED) -> tuple[np.ndarray, float]:
    from sklearn.manifold import TSNE

    perplexity = float(min(30.0, max(2.0, (len(points) - 1) / 3)))
    return TSNE(n_components=2, perplexity=perplexity, init="pca", random_state=seed,
                metric="cosine").fit_transform(points), perplexity


def project(main: dict, wo_h: dict | None) -> list[dict]:
    """Per task: 2-d points of skills, demo, OnIS and (where the variant ran it) OnIS wo/h."""
    other = {t["task_id"]: t for t in (wo_h or {}).get("tasks", [])}
    sk = np.asarray(main["skills"]["points"], np.float32)
    out = []
    for t in main["tasks"]:
        parts = [sk, np.asarray(t["demo"], np.float32), np.asarray(t["rollout"]["points"], np.float32)]
        o = other.get(t["task_id"])
        if o is not None:
            parts.append(np.asarray(o["rollout"]["points"], np.float32))
        Y, perplexity = tsne(np.concatenate(parts))
        split = np.split(Y, np.cumsum([len(p) for p in parts])[:-1])
        out.append({"task_id": t["task_id"], "subtasks": t["subtasks"], "skills": split[0],
                    "subtask": main["skills"]["subtask"], "demo": split[1], "onis": split[2],
                    "onis_completed": t["rollout"]["completed"],
                    "wo_h": split[3] if o is not None else None,
                    "wo_h_completed": o["rollout"]["completed"] if o is not None else None,
                    "perplexity": perplexity})
    return out


def maps_figure(maps: list[dict], out_path: str) -> str:
    from onis.report.figures import _plt, _save

    plt = _plt()
    n = len(maps)
    cols = min(3, n)
    rows = (n + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.8 * rows), squeeze=False)
    names = sorted(set(maps[0]["subtask"]))
    first = axes.flat[0]
    for ax, t in zip(axes.flat, maps):
        for i, name in enumerate(names):
            sel = [j for j, s in enumerate(t["subtask"]) if s == name]
            ax.scatter(t["skills"][sel, 0], t["skills"][sel, 1], marker="D", s=14,
                       color=_SKILL_COLOURS[i % len(_SKILL_COLOURS)], alpha=0.45,
                       label=name if ax is first else None)
        for key, color, lab in (("demo", "k", "Demo."), ("onis", "#1f77b4", "OnIS"), ("wo_h", "#d62728", "OnIS wo/h")):
            p = t[key]
            if p is not None and len(p):
                ax.plot(p[:, 0], p[:, 1], "-o", ms=3, lw=0.8, color=color, alpha=0.8, label=lab if ax is first else None)
        K = len(t["subtasks"])
        done = f"OnIS {t['onis_completed']}/{K}" + ("" if t["wo_h_completed"] is None else
                                                   f", wo/h {t['wo_h_completed']}/{K}")
        ax.set_title(f"task {t['task_id']}: " + " -> ".join(t["subtasks"]) + f"\n{done}", fontsize=7)
        ax.set_xticks([]), ax.set_yticks([])
    for ax in list(axes.flat)[n:]:
        ax.axis("off")
    fig.legend(loc="lower center", ncol=4, fontsize=7)
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    return _save(fig, out_path)


def write_maps(main_path: str | None, ablation_paths: Sequence[str], figures_dir: str,
               wo_h_root: str = "results/variants/no_h") -> tuple[str, list]:
    """(markdown, figures): empty without the main run's maps.  ``wo_h_root``: the output root
    of the variant without h (``onis.variants``, given by the caller)."""
    if not main_path or not os.path.exists(main_path):
        return "", []
    root = wo_h_root.rstrip("/") + "/"
    wo_h = next((p for p in ablation_paths if p.startswith(root) and os.path.exists(p) and is_maps(p)), None)
    maps = project(_load(main_path), _load(wo_h) if wo_h else None)
    if not maps:
        return "", []
    fig = maps_figure(maps, os.path.join(figures_dir, "tsne_maps.png"))
    rows = [f"| {t['task_id']} | {' -> '.join(t['subtasks'])} | {t['onis_completed']}/{len(t['subtasks'])} | "
            + ("–" if t["wo_h_completed"] is None else f"{t['wo_h_completed']}/{len(t['subtasks'])}") + " |"
            for t in maps]
    text = "\n".join([
        "## `fig:an1` / `fig:tsne-feat-appendix`: the semantic space of a demonstration and its imitation", "",
        "t-SNE (scikit-learn, cosine, seeded) of the CLIP window embeddings Phi_V of a video demonstration (Demo.), "
        "the S-OnIS rollout imitating it (OnIS) and the same episode with pi_tr trained without the dynamics "
        "embedding (OnIS wo/h, variant `no_h`), with the dataset's sub-trajectories by subtask (rhombuses): "
        "`paper_figures/tsne_maps.png`. Subtasks completed in order:", "",
        "| task | subtasks | OnIS | OnIS wo/h |", "|---|---|---:|---:|", *rows, ""])
    return text, [fig]
