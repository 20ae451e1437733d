"""Skill labelling (Appendix B): every step of the train data gets its inferred skill and
the skill-done label.

* S-OnIS: ``z_t = Phi_enc(v_{t:t+H})``, decoded as ``skills.s_onis.sequence`` says (video path; the paper's "we assign the inferred
  skill z_t = Phi_enc(v_{t:t+H}) to each tuple (s_t, v_t, l_t, a_t)") when ``skills.s_onis.label_at: start``;
  with ``middle`` step t gets the skill of the window centred on it, ``Phi_enc(v_{t-H/2:t+H/2})``
  (:func:`onis.skills.window_of_step`), the same alignment the prompt was trained with.
  ``skills.s_onis.label_boundaries: reward`` (ours): a skill runs from one per-subtask reward of the
  episode to the next, named by the instruction's order (``label_in_order``) or by Phi_enc's mean
  scores over the run (:meth:`onis.skills.s_onis.SOnIS.encode_video_rewarded`).
* U-OnIS: ``z_t = theta_l(Phi_L(l), s_{t-H:t})``, the quantized skill of the episode's own
  instruction (the code the BC objective shaped; theta_v is trained to reproduce it); with
  ``skills.u_onis.hold`` the window ends at step t's anchor (``onis.skills.u_onis.code_anchors``).
* ``done_t = 1`` iff the inferred skill changes at some i in [t-w, t+w] (``skills.decoder.done_window``).

File ``results/skills/labels_<enc>.h5``::

    /            attrs: encoder, n_skills, skill_dim, done_window, backbone, skill_names (JSON; S-OnIS),
                        episodes, steps
    /skill_set   float32 (n_skills, D)  the skill embeddings (S-OnIS z_L, U-OnIS the codebook)
    /data/cfg<c>/demo_<i>/skill        int16 (T,)   index into /skill_set
                         /skill_emb    float16 (T, D) = skill_set[skill] (gzip)
                         /done         uint8 (T,)
                         /skill_start  int32 (T,)   t0: first step of the current skill run
"""

from __future__ import annotations

import json
import logging
import time

import numpy as np
import torch

from onis.clip.embed import Embeddings, clip_window_embeddings
from onis.skills.windows import done_labels, segment_starts, window_of_step
from onis.stage_io import Inputs, emb_key
from onis.utils.progress import progress
from onis.utils.seeding import setup_torch

log = logging.getLogger(__name__)


class _Labeller:
    def __init__(self, encoder: str, path: str, sequence: str = "argmax", penalty: float = 0.0,
                 label_at: str = "start", in_order: bool = False, boundaries: str = "video"):
        self.encoder, self.sequence, self.penalty, self.label_at = encoder, sequence, penalty, label_at
        self.in_order = in_order   # S-OnIS: the episode's subtask order (its instruction) fixes its skills' order
        self.boundaries = boundaries   # S-OnIS: where its skills begin: video | reward (skills.s_onis.label_boundaries)
        if encoder == "s_onis":
            from onis.skills.s_onis import SOnIS

            self.enc = SOnIS.load(path)
            self.skill_set = self.enc.z_L.astype(np.float32)
            self.H = self.enc.H
            self.names = self.enc.skill_names
            self.backbone = self.enc.backbone
        else:
            from onis.skills import u_onis

            self.model, self.ck = u_onis.load(path)
            self.skill_set = self.model.vq.codebook.weight.detach().cpu().numpy().astype(np.float32)
            self.H = self.model.H
            self.names = None
            self.backbone = self.ck.get("backbone", "?")

    def label(self, ep, d: dict, emb: "Embeddings") -> np.ndarray:
        if self.encoder == "s_onis":
            fe, fi = emb.frames(ep.key)
            phi = clip_window_embeddings(fe, fi, ep.length, self.H)
            phi = phi[window_of_step(ep.length, self.H, self.label_at)]   # step j <- the window describing j
            order = [self.names.index(s) for s in ep.subtasks] if self.in_order else None
            if self.boundaries == "reward":
                return self.enc.encode_video_rewarded(phi, d["skill_boundaries"], order)
            if self.in_order:
                return self.enc.encode_video_in_order(phi, order, self.penalty)
            return self.enc.encode_video(phi, self.sequence, self.penalty)
        from onis.skills import u_onis

        ctx = u_onis.contexts(self.model, self.ck, [ep.instruction])[0]
        anchors = self.model.anchors(len(d["states"]), d.get("skill_boundaries"))
        return self.model.encode_language(ctx, torch.as_tensor(d["states"].astype(np.float32)),
                                          anchors=anchors).cpu().numpy()


def run_stage(cfg, encoder: str, inputs: "Inputs", out: str, threads: int, rec) -> dict:
    import h5py

    from onis.data.index import DatasetIndex
    from onis.utils.io import atomic_path
    from onis.utils.seeding import derive_seed

    t_start = time.time()
    setup_torch(threads, derive_seed(cfg.skills.seed, "label_skills", encoder))
    model_path = inputs.s_onis if encoder == "s_onis" else inputs.u_onis
    so = cfg.skills.s_onis
    lab = _Labeller(encoder, model_path, str(so.sequence), float(so.switch_penalty), str(so.label_at),
                    bool(so.label_in_order), so.label_boundaries or "video")
    w = int(cfg.skills.decoder.done_window)
    idx = DatasetIndex(inputs.index)
    embs: dict[str, Embeddings] = {}
    n_ep = n_steps = n_done = n_changes = 0
    used = np.zeros(len(lab.skill_set), np.int64)
    with atomic_path(out) as tmp, h5py.File(tmp, "w", track_order=True) as f:
        f.create_dataset("skill_set", data=lab.skill_set)
        for ep in progress(list(idx), desc=f"label {encoder}", unit="ep"):
            key = emb_key(ep.kind, ep.config_id)
            if encoder == "s_onis" and key not in embs:
                embs[key] = Embeddings(inputs.emb[key])
            # U-OnIS holding its codes until the next subtask reward (skills.u_onis.hold: reward) and S-OnIS
            # cutting its labels where it fired (skills.s_onis.label_boundaries: reward) read the reward
            d = ep.load(["states"] + (["skill_boundaries"] if lab.model.hold == "reward" else [])) \
                if encoder == "u_onis" else ep.load(["skill_boundaries"]) if lab.boundaries == "reward" else {}
            z = np.asarray(lab.label(ep, d, embs.get(key)), np.int64)
            done = done_labels(z, w)
            g = f.require_group(f"data/cfg{ep.config_id}").create_group(ep.key)
            g.create_dataset("skill", data=z.astype(np.int16))
            e = lab.skill_set[z].astype(np.float16)
            g.create_dataset("skill_emb", data=e, compression="gzip", compression_opts=4,
                             chunks=(min(len(z), 1024), e.shape[1]))
            g.create_dataset("done", data=done)
            g.create_dataset("skill_start", data=segment_starts(z).astype(np.int32))
            n_ep += 1
            n_steps += len(z)
            n_done += int(done.sum())
            n_changes += int((z[1:] != z[:-1]).sum())
            used += np.bincount(z, minlength=len(used))
        a = f.attrs
        a["encoder"] = encoder
        a["n_skills"] = int(len(lab.skill_set))
        a["skill_dim"] = int(lab.skill_set.shape[1])
        a["done_window"] = w
        a["backbone"] = str(lab.backbone)
        a["skill_names"] = json.dumps(lab.names)
        a["episodes"] = n_ep
        a["steps"] = n_steps
    for e in embs.values():
        e.close()
    stats = {"episodes": n_ep, "steps": n_steps, "done_fraction": n_done / max(1, n_steps),
             "changes_per_episode": n_changes / max(1, n_ep), "skills_used": int((used > 0).sum()),
             "seconds": time.time() - t_start}
    log.info("label %s: %s -> %s", encoder, stats, out)
    return stats


def read_labels(path: str):
    """{(config_id, demo key): {"skill", "done", "skill_start"}} and the skill set, attrs."""
    import h5py

    out = {}
    with h5py.File(path, "r") as f:
        skill_set = f["skill_set"][()]
        attrs = {k: (v.decode() if isinstance(v, bytes) else v) for k, v in f.attrs.items()}
        for cname, cg in f["data"].items():
            c = int(cname[3:])
            for key, g in cg.items():
                out[(c, key)] = {"skill": g["skill"][()].astype(np.int64), "done": g["done"][()],
                                 "skill_start": g["skill_start"][()].astype(np.int64)}
    return out, skill_set, attrs
