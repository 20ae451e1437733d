"""Training and model selection: from the trained checkpoints, the action
(BC) loss and the validation score against the update step, for pi_tr of each encoder and
every baseline -- a table in results/tables.md and ``paper_figures/training_curves.png``.

The validation score is the closed-loop score on the VALIDATION split (train tasks, own seeds,
training dynamics; :mod:`onis.evaluate.selection`): pi_tr with the true skills, a baseline with
its own demonstration of the task.  The deployed weights are the EMA's at the selected step.
"""
from __future__ import annotations

import os
from typing import Sequence

import numpy as np

ACTION_LOSS = ("bc", "rec", "loss")   # the action-prediction term of each model's curves, first present


def read_curves(path: str) -> dict:
    """{name, bc_step, bc, val_step, val_score, selected_step, steps} of one checkpoint."""
    import torch

    ck = torch.load(path, map_location="cpu", weights_only=False)
    if ck.get("kind") == "transfer":
        from onis.constants import METHOD_NAMES

        h = ck.get("history", {})
        name = f"pi_tr ({METHOD_NAMES.get(ck.get('skill_encoder'), ck.get('skill_encoder'))})"
        step, bc = list(h.get("step", [])), list(h.get("bc", []))
        steps = int(step[-1]) + 1 if step else 0          # the last step is always logged
        sel = h
    else:
        curves = ck.get("curves", {})
        key = next(k for k in ACTION_LOSS if k in curves)
        bc = list(curves[key])
        step = list(range(len(bc)))
        name, steps, sel = str(ck.get("variant", os.path.basename(path))), len(bc), ck.get("selection", {})
    return {"name": name, "path": path, "bc_step": step, "bc": bc, "steps": steps,
            "val_step": list(sel.get("val_step", [])), "val_score": list(sel.get("val_score", [])),
            "selected_step": sel.get("selected_step")}


def training_table(runs: Sequence[dict]) -> str:
    lines = ["## Training and model selection", "",
             "The action (BC) loss of each trained model and, where model selection is on, its closed-loop "
             "score on the validation split (train tasks, own seeds, training dynamics; never the eval tasks) "
             "at each validation; the deployed weights are the EMA's at the selected step (*final*: the last "
             "weights, selection off). *validation* = subtasks completed in order / K (pi_tr: with the true "
             "skills; a baseline: given the instruction or a validation demonstration's video). "
             "Curves: `paper_figures/training_curves.png`.",
             "", "| model | updates | action loss, last 5% | validation scores (step: score) | selected step |",
             "|---|---:|---:|---|---:|"]
    for r in runs:
        k = max(1, len(r["bc"]) // 20)
        last = float(np.mean(r["bc"][-k:])) if r["bc"] else float("nan")
        vals = ", ".join(f"{s}: {v:.2f}" for s, v in zip(r["val_step"], r["val_score"])) or "(selection off)"
        sel = r["selected_step"] if r["selected_step"] is not None else "final"
        lines.append(f"| {r['name']} | {r['steps']} | {last:.4f} | {vals} | {sel} |")
    return "\n".join(lines) + "\n"


def training_figure(runs: Sequence[dict], out_path: str) -> str:
    from onis.report.figures import _plt, _save

    plt = _plt()
    fig, (ax0, ax1) = plt.subplots(1, 2, figsize=(11, 3.8))
    for r in runs:
        line, = ax0.plot(r["bc_step"], r["bc"], lw=1, label=r["name"])
        if r["val_step"]:
            ax1.plot(r["val_step"], r["val_score"], "o-", color=line.get_color(), label=r["name"])
            if r["selected_step"] in r["val_step"]:
                i = r["val_step"].index(r["selected_step"])
                ax1.plot([r["selected_step"]], [r["val_score"][i]], "*", ms=14, color=line.get_color())
    ax0.set_yscale("log")
    ax0.set(xlabel="update step", ylabel="action (BC) loss", title="training loss")
    ax1.set(xlabel="update step", ylabel="validation score", ylim=(-0.02, 1.02),
            title="closed-loop validation (* = deployed)")
    ax0.legend(fontsize=7)
    return _save(fig, out_path)


def write_training(paths: Sequence[str], figures_dir: str) -> tuple[str, list, list]:
    """(table, figures, the read curves of the checkpoints that exist)."""
    runs = [read_curves(p) for p in paths if os.path.exists(p)]
    if not runs:
        return "", [], []
    return training_table(runs), [training_figure(runs, os.path.join(figures_dir, "training_curves.png"))], runs
