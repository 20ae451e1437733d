"""The "Semantic skills" table of ``results/tables.md``, from ``results/skills/semantic_eval.json`` only."""

from __future__ import annotations

import json
import math
from typing import Any

_ENC = (("s_onis", "S-OnIS"), ("u_onis", "U-OnIS"))
_MOD = ("video", "language")


def _pct(v: Any) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "–"
    return f"{100 * float(v):.1f}%"


def semantic_skills_table(path: str) -> str:
    with open(path) as f:
        res = json.load(f)
    w = res.get("done_window", 5)
    encs = res.get("encoders", {})
    H = {e: encs.get(e, {}).get("H", "H") for e, _ in _ENC}
    out = [
        "## Semantic skills",
        "",
        f"Skill sequence encoders and the skill decoder on the {res.get('eval_demos', '?')} held-out eval-task",
        f"demonstrations (`{path}`). *Per-step accuracy*: inferred skill == ground-truth subtask, over all steps;",
        f"the ground truth of a step is, for S-OnIS (window v_{{t:t+H}}, H = {H['s_onis']}), the subtask in progress at the",
        f"window's middle step t + (min(t+H, T) - t - 1) // 2, and for U-OnIS (states s_{{t-H+1..t}}, H = {H['u_onis']}),",
        "the subtask in progress at step t. S-OnIS language: the skill sequence Phi_enc(l) assigned to steps online",
        "by the decoder (Alg. 2); U-OnIS codes are mapped to subtasks by majority vote on the TRAIN data only.",
        "*Sequence match*: demonstrations whose inferred skill sequence (repeats collapsed) equals the true",
        f"subtask sequence. *Boundary P / R*: decoder Phi_dec, one predicted boundary per run of outputs > 0.5",
        f"(its middle step), a hit within +-{w} steps of a change of the ground truth above.",
        "",
        "| encoder | modality | per-step accuracy | sequence match | boundary precision | boundary recall | demos |",
        "|---|---|---:|---:|---:|---:|---:|",
    ]
    for e, label in _ENC:
        if e not in encs:
            continue
        for m in _MOD:
            r = encs[e].get(m, {})
            out.append(f"| {label} | {m} | {_pct(r.get('accuracy'))} | {_pct(r.get('sequence_match'))} | "
                       f"{_pct(r.get('boundary_precision'))} | {_pct(r.get('boundary_recall'))} | {r.get('demos', '–')} |")
    bbs = sorted({str(encs[e].get("backbone")) for e, _ in _ENC if e in encs})
    out.append("")
    out.append(f"CLIP backbone of these skills: {', '.join(bbs)}.")
    so = encs.get("s_onis") or {}
    if so.get("annotated_probe_accuracy") is not None:
        out.append(f"S-OnIS on its annotated training pairs: {_pct(so.get('annotated_train_accuracy'))} per window; "
                   f"a linear probe of the backbone's window embeddings on the same pairs (a diagnostic of the "
                   f"backbone, not a result): {_pct(so['annotated_probe_accuracy'])}.")
    u = encs.get("u_onis")
    if u and "codes_used_train" in u:
        out.append("")
        out.append(f"U-OnIS uses {u['codes_used_train']} of its {u.get('codebook_size', '?')} codes on the train data.")
    out.append("")
    return "\n".join(out)
