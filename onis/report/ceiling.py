"""The ceiling of Tables 1/2 and where episodes fail, from the evaluation artifacts only.

* "Skill transfer with true skills": each encoder's pi_tr given the TRUE current subtask's
  skill at every step (``results/eval/ceiling_<enc>.json``, stage ``evaluate_ceiling_<enc>``)
  beside the same pi_tr driven by its skill encoder from a video or a language
  demonstration (Tables 1/2), on the same episodes.  Where the ceiling is low, the
  controller (pi_tr, psi_enc), not the skills, limits the tables.
* "Where episodes fail": per subtask, how often an episode that reached it (all earlier
  subtasks of its task done) stops there, for the ceiling and the OnIS rows of Tables 1/2.
* "Trained vs unseen dynamics": the same runs split by the episode's |m| -- inside the
  training range (``dynamics.train_m``) or beyond it (the paper's test m ~ U[-0.45, 0.45]
  reaches past the trained [-0.3, 0.3]).
"""
from __future__ import annotations

from typing import Sequence

from onis.constants import CEILING_MODALITY, ENCODERS, LEVELS, METHOD_NAMES, MODALITIES, SUBTASKS, TASK_ORDERS
from onis.report.oneshot import _cell, load_results

_COLUMNS = ((CEILING_MODALITY, "true skills"), ("video", "video demo"), ("language", "language demo"))


def ceiling_table(runs: dict) -> str:
    """One row per (K, level); per encoder: pi_tr with true skills, with video, with language."""
    encs = [e for e in ENCODERS if (CEILING_MODALITY, METHOD_NAMES[e]) in runs]
    if not encs:
        return ""
    cols = [(mod, METHOD_NAMES[e], f"{METHOD_NAMES[e]} {label}") for e in encs for mod, label in _COLUMNS]
    keys = sorted({k for mod, m, _ in cols if (mod, m) in runs for k in runs[(mod, m)]["rows"]},
                  key=lambda k: (k[0], LEVELS.index(k[1])))
    n = {m: runs[(CEILING_MODALITY, m)]["episodes"] for _, m, _ in cols if (CEILING_MODALITY, m) in runs}
    out = ["## Skill transfer with true skills (the ceiling of Tables 1/2)", "",
           "Success rate in % [95% interval by episode], as in Tables 1/2 and on the same episodes. *true skills*: the "
           "encoder's pi_tr given the true current subtask's skill at every step, switched when the environment "
           "reports the subtask done (S-OnIS: the subtask's z_L; U-OnIS: the code its steps carry most often in "
           "the train labels -- a diagnostic of whether its codes are subtask skills: its pi_tr is trained on "
           "per-window codes, so its model selection runs its language path instead); no demonstration, skill encoder or skill decoder. *video / language demo*: the same "
           "pi_tr driven by the skill encoder from the demonstration (Tables 1/2). Not in the paper. Episodes: "
           + ", ".join(f"{m} {k}" for m, k in n.items()) + ".", "",
           "| K | non-st. | " + " | ".join(c[2] for c in cols) + " |", "|---|---|" + "---:|" * len(cols)]
    for K, lv in keys:
        out.append(f"| {K} | {lv} | " + " | ".join(_cell(runs.get((mod, m), {}).get("rows", {}).get((K, lv)), None,
                                                        show_paper=False) for mod, m, _ in cols) + " |")
    return "\n".join(out) + "\n"


def failures(episodes: Sequence[dict], subtasks: Sequence[str] = SUBTASKS) -> dict[str, tuple[int, int]]:
    """{subtask: (episodes that reached it, episodes that stopped at it)}, in the order of the
    scene's ``subtasks``: an episode that completed i of its K subtasks reached subtasks 0..i of
    its task and, when i < K, stopped at subtask i."""
    reached = {s: 0 for s in subtasks}
    stopped = {s: 0 for s in subtasks}
    for e in episodes:
        task = TASK_ORDERS[int(e["task_id"])][: int(e["K"])]
        done = int(e["completed"])
        for s in task[: done + 1]:
            reached[s] += 1
        if done < len(task):
            stopped[task[done]] += 1
    return {s: (reached[s], stopped[s]) for s in subtasks if reached[s]}


def failure_cell(f: dict, s: str) -> str:
    """``stopped% (stopped/reached)`` of subtask ``s`` in :func:`failures`' output; "–" if never reached."""
    return f"{100 * f[s][1] / f[s][0]:.0f}% ({f[s][1]}/{f[s][0]})" if s in f else "–"


def _ceiling_then_oneshot(runs: dict) -> list:
    """The (modality, method) keys of the ceilings and the OnIS rows present in ``runs``, per
    encoder: true skills, video, language."""
    return [(mod, METHOD_NAMES[e]) for e in ENCODERS for mod in (CEILING_MODALITY, *MODALITIES)
            if (mod, METHOD_NAMES[e]) in runs]


def failure_table(runs: dict) -> str:
    """Per run (the ceilings and the OnIS rows of Tables 1/2) and subtask: stopped / reached."""
    rows = [(key, failures(runs[key]["records"])) for key in _ceiling_then_oneshot(runs)]
    if not rows:
        return ""
    subtasks = [s for s in SUBTASKS if any(s in f for _, f in rows)]
    out = ["## Where episodes fail", "",
           "Per subtask: of the episodes that reached it (every earlier subtask of the task done), the % that stopped "
           "there (did not complete it), with the counts stopped / reached; all K and levels of Tables 1/2 pooled.",
           "", "| run | " + " | ".join(subtasks) + " |", "|---|" + "---:|" * len(subtasks)]
    for (mod, method), f in rows:
        label = f"{method} {dict(_COLUMNS)[mod]}"
        out.append(f"| {label} | " + " | ".join(failure_cell(f, s) for s in subtasks) + " |")
    return "\n".join(out) + "\n"


def dynamics_split_table(runs: dict, m_train: float) -> str:
    """Per run and K: score [95% interval] of the episodes with |m| <= m_train and > m_train
    (all levels pooled)."""
    from onis.utils.stats import mean_interval

    keys = _ceiling_then_oneshot(runs)
    if not keys:
        return ""
    Ks = sorted({int(e["K"]) for k in keys for e in runs[k]["records"]})

    def cell(eps):
        if not eps:
            return "–"
        m, lo, hi = mean_interval([float(e["score"]) for e in eps])
        return f"{100 * m:.1f} [{100 * lo:.0f}, {100 * hi:.0f}] ({len(eps)})"

    head = " | ".join(f"K = {K}, {rng}" for K in Ks for rng in (f"|m| <= {m_train:g}", f"|m| > {m_train:g}"))
    out = ["## Trained vs unseen dynamics", "",
           f"The runs above split by the episode's |m|: inside the training range (|m| <= {m_train:g}, "
           "`dynamics.train_m`) or beyond it (the paper's test m ~ U[-0.45, 0.45]); score in % [95% interval "
           "by episode] (episodes), all levels pooled. Not in the paper.", "",
           "| run | " + head + " |", "|---|" + "---:|" * (2 * len(Ks))]
    for mod, method in keys:
        eps = runs[(mod, method)]["records"]
        cells = []
        for K in Ks:
            k_eps = [e for e in eps if int(e["K"]) == K]
            inside = [e for e in k_eps if abs(float(e["m"])) <= m_train + 1e-9]
            cells += [cell(inside), cell([e for e in k_eps if e not in inside])]
        out.append(f"| {method} {dict(_COLUMNS)[mod]} | " + " | ".join(cells) + " |")
    return "\n".join(out) + "\n"


def write_ceiling(paths: Sequence[str], m_train: float | None = None, replicates: Sequence[str] = ()) -> str:
    """The ceiling table, where episodes fail, and (``m_train``: the largest trained |m|) the
    trained-vs-unseen dynamics split; ``replicates``: the seed variants' results (the cells:
    mean over the seeds; the failure breakdown and the split: the main seed's episodes)."""
    runs = load_results(paths, replicates=replicates)
    parts = [t for t in (ceiling_table(runs), failure_table(runs),
                         dynamics_split_table(runs, m_train) if m_train is not None else "") if t]
    return "\n".join(parts)
