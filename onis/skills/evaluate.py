"""Evaluation of the semantic skills, on two splits.

* ``validation`` (``val_demos.h5`` + ``emb_val_demos.h5``): demonstrations of the TRAIN tasks
  at training dynamics, own seeds.  Model and design choices are made here only: the S-OnIS
  video decoding candidates ``skills.selection`` are scored and the best is reported beside
  the configured one (``decoding_selection``).
* ``encoders`` (the table): the one-shot demonstrations of the EVAL tasks (``eval_demos.h5``
  + ``emb_eval_demos.h5``; never used in training or selection).

For each encoder (S-OnIS, U-OnIS) and modality (video, language):

* **per-step accuracy**: inferred skill (as a subtask) == the ground-truth subtask of the
  step, pooled over all steps.  Ground truth (``onis.skills.windows.ground_truth``): S-OnIS,
  whose skill ``z_t = Phi_enc(v_{t:t+H})`` describes the window of steps t .. t+H-1: the subtask
  in progress at the window's middle step ``t + (min(t+H, T) - t - 1) // 2``; U-OnIS, whose
  skill is inferred from ``s_{t-H+1} .. s_t``: the subtask in progress at step t.
* **sequence match**: fraction of demonstrations whose inferred skill sequence, repeats
  collapsed, equals the ground-truth subtask sequence.
* **boundary precision / recall** of the decoder Phi_dec: along the modality's inferred
  skills (t0 = start of the current skill run), each run of decoder outputs > 0.5 predicts
  one boundary at its middle step; the true boundaries are the changes of the
  ground-truth sequence above; a prediction within +-w steps (w = done_window) of a true
  boundary, one to one, is a hit.

Modalities:

* S-OnIS video: ``argmax_{z in z_L} sim(z, Phi_V(v_{t:t+H}))`` per step (``accuracy_argmax``),
  and the sequence decoded from these similarities as ``skills.s_onis.sequence`` says
  (``accuracy``, sequence match, boundaries; :mod:`onis.skills.sequence`).
* S-OnIS language: ``Phi_enc(l)``: the instruction's clauses (split by separators only), each
  embedded by the text tower with the learned prompt and mapped to the most similar learned
  skill of ``z_L`` (the sequence scored by *sequence match*; ``clause_accuracy``: clauses
  mapped to their true subtask); per step, the skills are
  assigned online as in Alg. 2 on the demonstration's states: start with the first skill,
  move to the next one when the decoder fires (output > 0.5 after having been <= 0.5 since
  the last switch), with ``s_{t0}`` reset to the current state.
* U-OnIS language: ``theta_l(Phi_L(l), s_{t-H:t})`` per step; video: ``argmax_{z in z_L}
  sim(z, theta_v(Phi_V(v_{0:T'}), s_{t-H:t}))`` with L the 24 tasks' instructions.
  Codes are mapped to subtasks by **majority vote on the TRAIN data only**: code c ->
  the most frequent ground-truth subtask (U-OnIS definition) among the train steps that
  ``labels_u_onis.h5`` labels c; codes never used on train data map to no subtask (wrong).
  ``clause_accuracy`` (language): the instruction's clauses whose position in the code sequence
  (mapped to subtasks, repeats collapsed) holds their true subtask; 0 for a demonstration whose
  sequence has another length than its instruction (as for S-OnIS).
  ``sequence_match_rewarded`` (U-OnIS with ``skills.u_onis.hold: reward``; a diagnostic): the
  sequence match of theta's codes taken where the demonstration's per-subtask reward falls (the
  labels' rule), i.e. theta's choice of skill given the true switch times.  With ``evaluation.
  u_onis_codes: held`` the ``sequence_match`` above holds the codes by Phi_dec along the recorded
  states, where the expert moves on right after each subtask; the deployed agent, holding its
  skill, stays at the done state until Phi_dec ends it, so the two bracket deployment.
"""

from __future__ import annotations

import logging
import time
from typing import Sequence

import numpy as np
import torch

from onis.constants import MODALITIES
from onis.clip import load_backbone
from onis.clip.embed import Embeddings, clip_window_embeddings, video_tokens
from onis.skills.windows import collapse, ground_truth, segment_starts, skill_names
from onis.stage_io import Inputs
from onis.utils.seeding import setup_torch
from onis.skills.sequence import decode

log = logging.getLogger(__name__)


# --------------------------------------------------------------------------- boundary metrics
def positive_runs(pred: np.ndarray) -> list[tuple[int, int]]:
    """[(start, end_inclusive)] of the runs of True."""
    p = np.asarray(pred, bool).astype(np.int8)
    d = np.diff(np.concatenate([[0], p, [0]]))
    return list(zip(np.flatnonzero(d == 1).tolist(), (np.flatnonzero(d == -1) - 1).tolist()))


def predicted_boundaries(done_pred: np.ndarray) -> list[int]:
    """One predicted skill boundary per run of positive decoder outputs: its middle step
    (the done label is a window centred on the change)."""
    return [(a + b) // 2 for a, b in positive_runs(done_pred)]


def true_boundaries(gt: np.ndarray) -> list[int]:
    """Steps i with gt_i != gt_{i+1} (the same convention as the done label)."""
    gt = np.asarray(gt)
    return np.flatnonzero(gt[:-1] != gt[1:]).tolist()


def match_boundaries(pred: Sequence[int], gt: Sequence[int], tol: int) -> int:
    """Number of one-to-one matches |p - g| <= tol (greedy, nearest first)."""
    pairs = sorted((abs(p - g), i, j) for i, p in enumerate(pred) for j, g in enumerate(gt) if abs(p - g) <= tol)
    used_p, used_g, n = set(), set(), 0
    for _, i, j in pairs:
        if i not in used_p and j not in used_g:
            used_p.add(i)
            used_g.add(j)
            n += 1
    return n


class _Acc:
    def __init__(self):
        self.correct = self.steps = self.seq_ok = self.demos = 0
        self.tp = self.n_pred = self.n_true = 0
        self.per_demo = []

    def add(self, pred_subtask, gt, inferred_seq, gt_seq, pred_b, true_b, tol):
        c = int((np.asarray(pred_subtask) == gt).sum())
        self.correct += c
        self.steps += len(gt)
        self.per_demo.append(c / max(1, len(gt)))
        self.demos += 1
        self.seq_ok += int(list(inferred_seq) == list(gt_seq))
        self.tp += match_boundaries(pred_b, true_b, tol)
        self.n_pred += len(pred_b)
        self.n_true += len(true_b)

    def result(self) -> dict:
        return {"accuracy": self.correct / max(1, self.steps), "accuracy_demo_mean": float(np.mean(self.per_demo)) if self.per_demo else None,
                "sequence_match": self.seq_ok / max(1, self.demos),
                "boundary_precision": self.tp / self.n_pred if self.n_pred else None,
                "boundary_recall": self.tp / self.n_true if self.n_true else None,
                "boundaries_predicted": self.n_pred, "boundaries_true": self.n_true,
                "demos": self.demos, "steps": self.steps}


def _decoder_boundaries(dec, states: torch.Tensor, z_idx: np.ndarray, skill_set: torch.Tensor) -> list[int]:
    t0 = torch.as_tensor(segment_starts(z_idx))
    p = dec.prob(states[t0], states, skill_set[torch.as_tensor(z_idx)])
    return predicted_boundaries((p > 0.5).cpu().numpy())


def rollout_language(dec, states: torch.Tensor, seq: list[int], skill_set: torch.Tensor):
    """Alg.-2-style online skill assignment along recorded states (see module docstring).
    Returns (skill per step, predicted boundaries = the steps of the runs' middles)."""
    T = states.shape[0]
    k, t0, armed = 0, 0, False
    z = np.zeros(T, np.int64)
    fired = np.zeros(T, bool)
    for t in range(T):
        z[t] = seq[k]
        p = float(dec.prob(states[t0:t0 + 1], states[t:t + 1], skill_set[seq[k]][None])[0])
        fired[t] = p > 0.5
        if p > 0.5 and armed and k < len(seq) - 1:
            k, t0, armed = k + 1, t, False
        elif p <= 0.5:
            armed = True
    return z, fired


def _demo_truth(ep, names, encoder: str, H: int):
    """States (tensor), ground truth per step, its collapsed sequence and true boundaries."""
    d = ep.load(["states", "subtask_ids"])
    gt = ground_truth(d["subtask_ids"], ep.subtasks, names, encoder, H)
    return torch.as_tensor(d["states"].astype(np.float32)), gt, collapse(gt), true_boundaries(gt)


def code_to_subtask(cfg, labels_path: str, index, H: int) -> np.ndarray:
    """Majority vote on the TRAIN data: code -> global subtask index (-1: unused)."""
    from onis.skills.labels import read_labels

    labels, skill_set, _ = read_labels(labels_path)
    names = skill_names(cfg)
    counts = np.zeros((len(skill_set), len(names)), np.int64)
    for ep in index:  # train episodes
        d = ep.load(["subtask_ids"])
        gt = ground_truth(d["subtask_ids"], ep.subtasks, names, "u_onis", H)
        z = labels[(ep.config_id, ep.key)]["skill"]
        np.add.at(counts, (z, gt), 1)
    m = counts.argmax(1)
    m[counts.sum(1) == 0] = -1
    return m, counts


def subtask_codes(cfg, labels_path: str, index, H: int) -> dict[str, int]:
    """U-OnIS's "true skill" of each subtask: the code its steps carry most often in the
    TRAIN labels (the labels pi_tr was trained on)."""
    _, counts = code_to_subtask(cfg, labels_path, index, H)
    names = skill_names(cfg)
    return {n: int(counts[:, j].argmax()) for j, n in enumerate(names) if counts[:, j].sum() > 0}


SPLITS = ("val", "eval")   # validation demos of the train tasks (selection) | eval-task demos (the table)


def _s_onis_split(enc, dec, demos, emb, names, tol, seq_method, seq_pen, text_enc) -> dict:
    zl = torch.as_tensor(enc.z_L)
    acc = {m: _Acc() for m in MODALITIES}
    argmax_correct = 0
    clause_ok = clauses = 0
    for ep in demos:
        st, gt, gseq, tb = _demo_truth(ep, names, "s_onis", enc.H)
        fe, fi = emb.frames(ep.key)
        sim = enc.scores(clip_window_embeddings(fe, fi, ep.length, enc.H))
        zv = decode(sim, seq_method, seq_pen)
        argmax_correct += int((sim.argmax(1) == gt).sum())
        acc["video"].add(zv, gt, collapse(zv), gseq, _decoder_boundaries(dec, st, zv, zl), tb, tol)
        seq = enc.encode_language(ep.instruction, text_enc)   # clauses -> text tower -> nearest z_L
        true = [names.index(s) for s in ep.subtasks]
        clauses += len(true)
        clause_ok += sum(int(a == b) for a, b in zip(seq, true)) if len(seq) == len(true) else 0
        zlang, fired = rollout_language(dec, st, seq, zl)
        acc["language"].add(zlang, gt, collapse(seq), gseq, predicted_boundaries(fired), tb, tol)
    out = {m: a.result() for m, a in acc.items()}
    out["video"]["accuracy_argmax"] = argmax_correct / max(1, acc["video"].steps)
    out["language"]["clause_accuracy"] = clause_ok / max(1, clauses)
    return out


def _u_onis_split(model, ck, dec, cmap, demos, emb, names, tol, switch=None) -> dict:
    """``switch``: a :class:`~onis.skills.switching.SkillSwitch` where deployment holds the codes
    (``evaluation.u_onis_codes: held``): theta's per-step codes are then held as deployment would
    hold them along the demonstration's states."""
    from onis.skills import u_onis
    from onis.skills.switching import held_sequence

    book = model.vq.codebook.weight.detach()
    texts_all = u_onis.contexts(model, ck, ck["instructions"])
    acc = {m: _Acc() for m in MODALITIES}
    clause_ok = clauses = 0
    rewarded = {m: 0 for m in MODALITIES}
    for ep in demos:
        st, gt, gseq, tb = _demo_truth(ep, names, "u_onis", model.H)
        fe, _ = emb.frames(ep.key)
        vt = torch.as_tensor(video_tokens(fe, int(model.n_video_tokens)))
        ctx_l = u_onis.contexts(model, ck, [ep.instruction])[0]
        # hold: reward -- deployment sees no reward: per-step codes, which the decoder holds
        anchors = np.arange(len(st)) if model.hold == "reward" else None
        codes_v = model.encode_video(vt, st, texts_all, anchors=anchors).cpu().numpy()
        codes_l = model.encode_language(ctx_l, st, anchors=anchors).cpu().numpy()
        if model.hold == "reward":   # theta's codes where the demonstration's rewards fall (module docstring)
            at = model.anchors(len(st), ep.load(["skill_boundaries"])["skill_boundaries"])
            for m, c in (("video", model.encode_video(vt, st, texts_all, anchors=at)),
                         ("language", model.encode_language(ctx_l, st, anchors=at))):
                rewarded[m] += int(list(collapse(cmap[c.cpu().numpy()])) == list(gseq))
        if switch is not None:
            codes_v, codes_l = (held_sequence(switch, book, c, st.numpy()) for c in (codes_v, codes_l))
        for m, codes in (("video", codes_v), ("language", codes_l)):
            sub = cmap[codes]
            acc[m].add(sub, gt, collapse(sub), gseq, _decoder_boundaries(dec, st, codes, book), tb, tol)
        seq, true = collapse(cmap[codes_l]), [names.index(s) for s in ep.subtasks]
        clauses += len(true)
        clause_ok += sum(int(a == b) for a, b in zip(seq, true)) if len(seq) == len(true) else 0
    out = {m: a.result() for m, a in acc.items()}
    out["language"]["clause_accuracy"] = clause_ok / max(1, clauses)
    if model.hold == "reward":
        for m in MODALITIES:
            out[m]["sequence_match_rewarded"] = rewarded[m] / max(1, out[m]["demos"])
    return out


def decoding_selection(enc, demos, emb, names, sequences, penalties) -> list[dict]:
    """S-OnIS video decoding candidates scored on ``demos`` (the VALIDATION split): per
    (method, penalty), per-step accuracy and sequence match; ``argmax`` ignores the penalty."""
    cache = []
    for ep in demos:
        d = ep.load(["subtask_ids"])
        gt = ground_truth(d["subtask_ids"], ep.subtasks, names, "s_onis", enc.H)
        fe, fi = emb.frames(ep.key)
        cache.append((gt, enc.scores(clip_window_embeddings(fe, fi, ep.length, enc.H))))
    rows = []
    for method in sequences:
        for pen in ([0.0] if method == "argmax" else penalties):
            correct = steps = seq_ok = 0
            for gt, sim in cache:
                z = decode(sim, method, float(pen))
                correct += int((z == gt).sum())
                steps += len(gt)
                seq_ok += int(collapse(z) == collapse(gt))
            rows.append({"sequence": method, "switch_penalty": float(pen), "accuracy": correct / max(1, steps),
                         "sequence_match": seq_ok / max(1, len(cache)), "demos": len(cache)})
    return rows


def best_decoding(rows: list[dict]) -> dict:
    """The selection rule: highest sequence match, then per-step accuracy, then the smaller penalty."""
    return max(rows, key=lambda r: (r["sequence_match"], r["accuracy"], -r["switch_penalty"]))


def run_stage(cfg, inputs: "Inputs", out: str, threads: int, rec) -> dict:
    from onis.data.index import DatasetIndex
    from onis.skills import decoder as decmod
    from onis.skills import u_onis
    from onis.skills.s_onis import SOnIS
    from onis.utils.io import atomic_write_json
    from onis.utils.seeding import derive_seed

    t_start = time.time()
    setup_torch(threads, derive_seed(cfg.skills.seed, "eval_skills"))
    tol = int(cfg.skills.decoder.done_window)
    names = skill_names(cfg)
    idx = DatasetIndex(inputs.index)
    kinds = {"val": "val_demos", "eval": "eval_demos"}
    demos = {sp: list(idx.episodes(kind=kinds[sp])) for sp in SPLITS}
    emb = {sp: Embeddings(inputs.emb[kinds[sp]]) for sp in SPLITS}
    res: dict = {"definitions": __doc__.strip(), "done_window": tol, "skill_names": names, "encoders": {},
                 "validation": {"encoders": {}}}
    where = {"eval": res["encoders"], "val": res["validation"]["encoders"]}

    # ------------------------------------------------------------ S-OnIS
    if inputs.s_onis:
        enc = SOnIS.load(inputs.s_onis)
        dec, _ = decmod.load(inputs.decoders["s_onis"])
        seq_method, seq_pen = str(cfg.skills.s_onis.sequence), float(cfg.skills.s_onis.switch_penalty)
        text_enc = enc.text_encoder(load_backbone(inputs.backbone))
        for sp in SPLITS:
            r = _s_onis_split(enc, dec, demos[sp], emb[sp], names, tol, seq_method, seq_pen, text_enc)
            r["sequence_decoding"] = {"method": seq_method, "switch_penalty": seq_pen}
            r.update(backbone=enc.backbone, H=enc.H, annotated_train_accuracy=enc.train_accuracy,
                     annotated_probe_accuracy=enc.probe_accuracy)
            where[sp]["s_onis"] = r
        sel = cfg.skills.selection
        rows = decoding_selection(enc, demos["val"], emb["val"], names, list(sel.sequence),
                                  [float(x) for x in sel.switch_penalty])
        best = best_decoding(rows)
        res["validation"]["decoding_selection"] = {
            "rule": "max sequence match, then per-step accuracy, then the smaller penalty (validation demos)",
            "candidates": rows, "best": best, "configured": {"sequence": seq_method, "switch_penalty": seq_pen},
            # the configured choice is (one of) the best when its validation scores tie the best's
            "configured_is_best": any(
                r["sequence"] == seq_method and (seq_method == "argmax" or abs(r["switch_penalty"] - seq_pen) < 1e-12)
                and (r["sequence_match"], r["accuracy"]) == (best["sequence_match"], best["accuracy"]) for r in rows)}

    # ------------------------------------------------------------ U-OnIS
    if inputs.u_onis:
        model, ck = u_onis.load(inputs.u_onis)
        dec, _ = decmod.load(inputs.decoders["u_onis"])
        cmap, counts = code_to_subtask(cfg, inputs.labels["u_onis"], idx, model.H)
        ev = cfg.evaluation
        switch = None
        if (ev.u_onis_codes or "online") == "held":
            from onis.skills.switching import SkillSwitch

            switch = SkillSwitch(dec, ev.decoder_threshold, ev.min_skill_steps, ev.decoder_hold)
        for sp in SPLITS:
            r = _u_onis_split(model, ck, dec, cmap, demos[sp], emb[sp], names, tol, switch)
            r.update(backbone=ck.get("backbone", "?"), H=model.H, code_to_subtask=cmap.tolist(),
                     codes_used_train=int((counts.sum(1) > 0).sum()), codebook_size=int(cfg.skills.u_onis.codebook_size))
            where[sp]["u_onis"] = r
    for e in emb.values():
        e.close()
    res["eval_demos"] = len(demos["eval"])
    res["validation"]["val_demos"] = len(demos["val"])
    res["profile"] = cfg.profile
    atomic_write_json(out, res)
    stats = {f"{sp}.{e}.{m}.{k}": v for sp in SPLITS for e, r in where[sp].items() for m in MODALITIES
             for k, v in r[m].items() if isinstance(v, (int, float))}
    stats["seconds"] = time.time() - t_start
    log.info("eval skills: %s", {k: round(v, 3) for k, v in stats.items() if "accuracy" in k or "match" in k})
    return stats
