"""Evaluation of the semantic skills on the held-out EVAL-task demonstrations.

For each encoder (S-OnIS, U-OnIS) and modality (video, language), over the one-shot
demonstrations of the eval tasks (``eval_demos.h5`` + ``emb_eval_demos.h5``; never used
in training):

* **per-step accuracy**: inferred skill (as a subtask) == the ground-truth subtask of the
  step, pooled over all steps.  Ground truth (``common.ground_truth``): S-OnIS, whose skill
  ``z_t = Phi_enc(v_{t:t+H})`` describes the window of steps t .. t+H-1: the subtask in
  progress at the window's middle step ``t + (min(t+H, T) - t - 1) // 2``; U-OnIS, whose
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
* S-OnIS language: ``Phi_enc(l)`` = the prompted embeddings of the parsed subtask
  instructions (the sequence scored by *sequence match*); per step, the skills are
  assigned online as in Alg. 2 on the demonstration's states: start with the first skill,
  move to the next one when the decoder fires (output > 0.5 after having been <= 0.5 since
  the last switch), with ``s_{t0}`` reset to the current state.
* U-OnIS language: ``theta_l(Phi_L(l), s_{t-H:t})`` per step; video: ``argmax_{z in z_L}
  sim(z, theta_v(Phi_V(v_{0:T'}), s_{t-H:t}))`` with L the 24 tasks' instructions.
  Codes are mapped to subtasks by **majority vote on the TRAIN data only**: code c ->
  the most frequent ground-truth subtask (U-OnIS definition) among the train steps that
  ``labels_u_onis.h5`` labels c; codes never used on train data map to no subtask (wrong).
"""

from __future__ import annotations

import logging
import time

import numpy as np
import torch

from onis.skills import common

log = logging.getLogger(__name__)

MODALITIES = ("video", "language")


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
        self.tp += common.match_boundaries(pred_b, true_b, tol)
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
    t0 = torch.from_numpy(common.segment_starts(z_idx))
    p = dec.prob(states[t0], states, skill_set[torch.from_numpy(z_idx)])
    return common.predicted_boundaries((p > 0.5).numpy())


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
    gt = common.ground_truth(d["subtask_ids"], ep.subtasks, names, encoder, H)
    return torch.from_numpy(d["states"].astype(np.float32)), gt, common.collapse(gt), common.true_boundaries(gt)


def code_to_subtask(cfg, labels_path: str, index, H: int) -> np.ndarray:
    """Majority vote on the TRAIN data: code -> global subtask index (-1: unused)."""
    from onis.skills.labels import read_labels

    labels, skill_set, _ = read_labels(labels_path)
    names = common.skill_names(cfg)
    counts = np.zeros((len(skill_set), len(names)), np.int64)
    for ep in index:  # train episodes
        d = ep.load(["subtask_ids"])
        gt = common.ground_truth(d["subtask_ids"], ep.subtasks, names, "u_onis", H)
        z = labels[(ep.config_id, ep.key)]["skill"]
        np.add.at(counts, (z, gt), 1)
    m = counts.argmax(1)
    m[counts.sum(1) == 0] = -1
    return m, counts


def run_stage(cfg, inputs: "common.Inputs", out: str, threads: int, rec) -> dict:
    from onis.data.index import DatasetIndex
    from onis.skills import decoder as decmod
    from onis.skills import u_onis
    from onis.skills.s_onis import SOnIS
    from onis.skills.sequence import decode
    from onis.utils.io import atomic_write_json
    from onis.utils.seeding import derive_seed

    t_start = time.time()
    common.setup_torch(threads, derive_seed(cfg.skills.seed, "eval_skills"))
    tol = int(cfg.skills.decoder.done_window)
    names = common.skill_names(cfg)
    idx = DatasetIndex(inputs.index)
    demos = list(idx.episodes(kind="eval_demos"))
    emb = common.Embeddings(inputs.emb["eval_demos"])
    res: dict = {"definitions": __doc__.strip(), "done_window": tol, "skill_names": names, "encoders": {}}

    # ------------------------------------------------------------ S-OnIS
    if inputs.s_onis:
        enc = SOnIS.load(inputs.s_onis)
        dec, _ = decmod.load(inputs.decoders["s_onis"])
        zl = torch.from_numpy(enc.z_L)
        acc = {m: _Acc() for m in MODALITIES}
        seq_method, seq_pen = str(cfg.skills.s_onis.sequence), float(cfg.skills.s_onis.switch_penalty)
        argmax_correct = 0
        for ep in demos:
            st, gt, gseq, tb = _demo_truth(ep, names, "s_onis", enc.H)
            fe, fi = emb.frames(ep.key)
            sim = enc.scores(common.clip_window_embeddings(fe, fi, ep.length, enc.H))
            zv = decode(sim, seq_method, seq_pen)
            raw = sim.argmax(1)
            argmax_correct += int((raw == gt).sum())
            acc["video"].add(zv, gt, common.collapse(zv), gseq, _decoder_boundaries(dec, st, zv, zl), tb, tol)
            seq = enc.encode_language(ep.instruction)
            zlang, fired = rollout_language(dec, st, seq, zl)
            acc["language"].add(zlang, gt, common.collapse(seq), gseq, common.predicted_boundaries(fired), tb, tol)
        res["encoders"]["s_onis"] = {m: a.result() for m, a in acc.items()}
        res["encoders"]["s_onis"]["video"]["accuracy_argmax"] = argmax_correct / max(1, acc["video"].steps)
        res["encoders"]["s_onis"]["sequence_decoding"] = {"method": seq_method, "switch_penalty": seq_pen}
        res["encoders"]["s_onis"]["backbone"] = enc.backbone
        res["encoders"]["s_onis"]["H"] = enc.H
        res["encoders"]["s_onis"]["annotated_train_accuracy"] = enc.train_accuracy
        res["encoders"]["s_onis"]["annotated_probe_accuracy"] = enc.probe_accuracy

    # ------------------------------------------------------------ U-OnIS
    if inputs.u_onis:
        model, ck = u_onis.load(inputs.u_onis)
        dec, _ = decmod.load(inputs.decoders["u_onis"])
        cmap, counts = code_to_subtask(cfg, inputs.labels["u_onis"], idx, model.H)
        book = model.vq.codebook.weight.detach()
        texts_all = ck["texts"]
        text_of = {s: texts_all[i] for i, s in enumerate(ck["instructions"])}
        acc = {m: _Acc() for m in MODALITIES}
        p = cfg.skills.u_onis
        for ep in demos:
            st, gt, gseq, tb = _demo_truth(ep, names, "u_onis", model.H)
            fe, _ = emb.frames(ep.key)
            vt = torch.from_numpy(common.video_tokens(fe, int(model.n_video_tokens)))
            codes_v = model.encode_video(vt, st, texts_all).numpy()
            if ep.instruction not in text_of:
                raise ValueError(f"eval instruction {ep.instruction!r} not among the stored instruction set")
            codes_l = model.encode_language(text_of[ep.instruction], st).numpy()
            for m, codes in (("video", codes_v), ("language", codes_l)):
                sub = cmap[codes]
                acc[m].add(sub, gt, common.collapse(sub), gseq, _decoder_boundaries(dec, st, codes, book), tb, tol)
        res["encoders"]["u_onis"] = {m: a.result() for m, a in acc.items()}
        res["encoders"]["u_onis"]["backbone"] = ck.get("backbone", "?")
        res["encoders"]["u_onis"]["H"] = model.H
        res["encoders"]["u_onis"]["code_to_subtask"] = cmap.tolist()
        res["encoders"]["u_onis"]["codes_used_train"] = int((counts.sum(1) > 0).sum())
        res["encoders"]["u_onis"]["codebook_size"] = int(p.codebook_size)
    emb.close()
    res["eval_demos"] = len(demos)
    res["profile"] = cfg.profile
    atomic_write_json(out, res)
    stats = {f"{e}.{m}.{k}": v for e, r in res["encoders"].items() for m in MODALITIES
             for k, v in r[m].items() if isinstance(v, (int, float))}
    stats["seconds"] = time.time() - t_start
    log.info("eval skills: %s", {k: round(v, 3) for k, v in stats.items() if "accuracy" in k or "match" in k})
    return stats
