"""The "Semantic skills" table of ``results/tables.md``, from ``results/skills/semantic_eval.json`` only."""

from __future__ import annotations

import json
import math
from typing import Any

from onis.constants import MODALITIES

_ENC = (("s_onis", "S-OnIS"), ("u_onis", "U-OnIS"))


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
        f"demonstrations and the {(res.get('validation') or {}).get('val_demos', '?')} validation demonstrations (`{path}`). *Per-step accuracy*: inferred skill == ground-truth subtask, over all steps;",
        f"the ground truth of a step is, for S-OnIS (window v_{{t:t+H}}, H = {H['s_onis']}), the subtask in progress at the",
        f"window's middle step t + (min(t+H, T) - t - 1) // 2, and for U-OnIS (states s_{{t-H+1..t}}, H = {H['u_onis']}),",
        "the subtask in progress at step t. S-OnIS language: the skill sequence Phi_enc(l) assigned to steps online",
        "by the decoder (Alg. 2); U-OnIS codes are mapped to subtasks by majority vote on the TRAIN data only.",
        "*Sequence match*: demonstrations whose inferred skill sequence (repeats collapsed) equals the true",
        "subtask sequence. *Boundary P / R*: decoder Phi_dec, one predicted boundary per run of outputs > 0.5",
        f"(its middle step), a hit within +-{w} steps of a change of the ground truth above.",
        "",
        "S-OnIS language goes through the learned encoder: the instruction is split into clauses by separators",
        "only, each clause is embedded by the text tower with the learned prompt and mapped to the nearest learned",
        "skill (*clause accuracy*: clauses mapped to their true subtask). Split **eval**: the eval-task demonstrations",
        "(read by no training or selection step); split **val**: the validation demonstrations of the TRAIN tasks",
        "(training dynamics, own seeds), on which every choice is made.",
        "",
        "| split | encoder | modality | per-step accuracy | sequence match | clause accuracy | boundary precision | boundary recall | demos |",
        "|---|---|---|---:|---:|---:|---:|---:|---:|",
    ]
    val = (res.get("validation") or {}).get("encoders", {})
    for split, block in (("eval", encs), ("val", val)):
        for e, label in _ENC:
            if e not in block:
                continue
            for m in MODALITIES:
                r = block[e].get(m, {})
                out.append(f"| {split} | {label} | {m} | {_pct(r.get('accuracy'))} | {_pct(r.get('sequence_match'))} | "
                           f"{_pct(r.get('clause_accuracy'))} | {_pct(r.get('boundary_precision'))} | "
                           f"{_pct(r.get('boundary_recall'))} | {r.get('demos', '–')} |")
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
    sel = (res.get("validation") or {}).get("decoding_selection")
    if sel:
        out += _selection_table(sel)
    out.append("")
    return "\n".join(out)


def _selection_table(sel: dict) -> list[str]:
    best, conf = sel["best"], sel["configured"]
    out = ["", "### Model selection (validation split)", "",
           f"S-OnIS video skill-sequence decoding, scored on the {best.get('demos', '?')} validation demonstrations of the",
           f"train tasks; rule: {sel['rule']}. Configured (`skills.s_onis`): `{conf['sequence']}`, penalty "
           f"{conf['switch_penalty']:g}; best on validation: `{best['sequence']}`, penalty {best['switch_penalty']:g}"
           f" ({'the configured choice scores as well as the best' if sel.get('configured_is_best') else 'the configured choice is NOT the best'}).",
           "", "| decoding | switch penalty | per-step accuracy | sequence match |", "|---|---:|---:|---:|"]
    for r in sel["candidates"]:
        mark = " **(best)**" if r == best else ""
        out.append(f"| {r['sequence']}{mark} | {r['switch_penalty']:g} | {_pct(r['accuracy'])} | {_pct(r['sequence_match'])} |")
    return out
