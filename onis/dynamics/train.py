"""Joint training of psi_enc, psi_dec and pi_tr: the paper's Algorithm 1.

Per batch of (tau_t, z_t) drawn from the dataset:

    loss_bc  = || a_t - pi_tr(s_t, z_t, psi_enc(tau_t)) ||^2                  (equ:L_BC)
    loss_con = contrastive loss on psi_enc of positive pairs (tau_tj, tau_tk) (equ:L_CON)
    loss_rec = mean_{t-H0 <= i < t} || a_i - psi_dec(s_i, s_{i+1}, psi_enc(tau_t)) ||^2 (equ:L_REC)

    psi_enc <- grad(loss_bc + loss_con + loss_rec)   (+ the VQ codebook/commitment terms)
    psi_dec <- grad(loss_rec)
    pi_tr   <- grad(loss_bc)

One backward pass of the sum gives exactly these updates: each module only appears in the
losses Algorithm 1 updates it with.  Each module has its own Adam optimizer and learning
rate (Appendix B: psi_enc 5.55e-4, psi_dec 1e-4, pi_tr 1e-4).  The ablation switches
``contrastive``, ``vq`` and ``recon`` drop the respective term (Table `tbl: ablation_contrastive`).

Input of psi_enc (our decision, ``dynamics_encoder.input_dims``): the proprioceptive part of the state
(hand xyz and gripper, the first 4 dims) with the actions.  The object dims hold each
episode's layout (initial positions, goals), constant within an episode: with them the
contrastive loss, whose positives are two windows of one trajectory, is solved by
recognising the episode instead of its dynamics.  The hand displacement against the
action is what reveals w_t, and it is all in the proprioceptive dims.

Padding: steps of tau_t before the episode start (t < H0) repeat the first state with a
zero action; their transitions are left out of loss_rec.
"""
from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np
import torch
import torch.nn.functional as F

from onis.nn import paired_info_nce
from onis.params import DynamicsEncoder as DynamicsEncoderParams
from onis.params import SkillTransfer as SkillTransferParams
from onis.train import Selection, fit

from .batching import FlatBatcher
from .dynamics_encoder import DynamicsEncoder, InverseDynamicsDecoder
from .legacy import upgrade_config, upgrade_encoder_state
from .sampling import subtrajectories
from .skill_transfer import SkillTransfer

log = logging.getLogger(__name__)

# the recorded curves of a run (every ``log_every`` steps and the last): the checkpoint's history
HISTORY = ("step", "bc", "con", "rec", "vq", "codes_used")


@dataclass
class Episode:
    states: np.ndarray     # (T, S) float32
    actions: np.ndarray    # (T, A) float32: the recorded (clean expert) action, pi_tr's label
    skills: np.ndarray     # (T, Dz) float32: the semantic skill z_t of every step
    executed: np.ndarray | None = None   # (T, A) the action sent to the env (DART: with its noise);
    #                                      psi_enc's tau and psi_dec's target read it (None: = actions)


@dataclass(frozen=True)
class TransferConfig:
    """Algorithm 1's hyperparameters: the two params sections it reads, under their own
    names (``dynamics_encoder``: psi_enc, q, psi_dec, the contrast and the ablation
    switches; ``skill_transfer``: pi_tr, batch size and steps), plus the stage's seed."""

    dynamics_encoder: DynamicsEncoderParams
    skill_transfer: SkillTransferParams
    seed: int = 0            # the stage's derived seed (onis.utils.seeding.derive_seed)
    log_every: int = 50

    @classmethod
    def from_config(cls, cfg, seed: int = 0, **kw) -> "TransferConfig":
        return cls(cfg.dynamics_encoder, cfg.skill_transfer, seed=seed, **kw)

    def to_dict(self) -> dict:
        return {"dynamics_encoder": self.dynamics_encoder.to_dict(), "skill_transfer": self.skill_transfer.to_dict(),
                "seed": self.seed, "log_every": self.log_every}

    @classmethod
    def from_dict(cls, d: dict) -> "TransferConfig":
        d = upgrade_config(d)
        return cls(DynamicsEncoderParams.build(d["dynamics_encoder"]), SkillTransferParams.build(d["skill_transfer"]),
                   seed=int(d["seed"]), log_every=int(d["log_every"]))


@dataclass
class TransferModel:
    """The trained modules plus the state normalisation they expect."""

    encoder: DynamicsEncoder
    decoder: InverseDynamicsDecoder
    policy: SkillTransfer
    state_mean: np.ndarray
    state_std: np.ndarray
    config: TransferConfig
    history: dict = field(default_factory=dict)

    def norm(self, s):
        return (s - self.state_mean) / self.state_std

    def state_dict(self) -> dict:
        first = self.policy.net.net[0]
        dims = {"state": int(self.state_mean.shape[-1]), "action": int(self.policy.net.net[-1].out_features)}
        h_dim = self.config.dynamics_encoder.codebook_dim if self.policy.use_h else 0
        dims["skill"] = int(first.in_features) - dims["state"] - h_dim
        return {"encoder": self.encoder.state_dict(), "decoder": self.decoder.state_dict(),
                "policy": self.policy.state_dict(), "state_mean": self.state_mean, "dims": dims,
                "state_std": self.state_std, "config": self.config.to_dict(), "history": self.history}


def build_modules(cfg: TransferConfig, state_dim: int, action_dim: int, skill_dim: int):
    de, st = cfg.dynamics_encoder, cfg.skill_transfer
    enc = DynamicsEncoder(de.input_dims, action_dim, de.hidden, de.codebook_dim, de.codebook_size, vq=de.vq,
                          n_fc_layers=de.n_fc_layers, recurrent=de.recurrent, activation=de.activation)
    dec = InverseDynamicsDecoder(state_dim, action_dim, de.codebook_dim, de.decoder.hidden, de.decoder.n_layers,
                                 activation=de.decoder.activation)
    pol = SkillTransfer(state_dim, skill_dim, de.codebook_dim, action_dim, st.hidden, st.n_layers,
                        activation=st.activation, use_h=st.dynamics_embedding)
    return enc, dec, pol


def load_model(blob: dict) -> TransferModel:
    cfg = TransferConfig.from_dict(blob["config"])
    d = blob["dims"]
    enc, dec, pol = build_modules(cfg, d["state"], d["action"], d["skill"])
    enc.load_state_dict(upgrade_encoder_state(blob["encoder"]))
    dec.load_state_dict(blob["decoder"]); pol.load_state_dict(blob["policy"])
    return TransferModel(enc, dec, pol, blob["state_mean"], blob["state_std"], cfg, blob.get("history", {}))


def train_transfer(episodes: list[Episode], cfg: TransferConfig, progress: bool = True,
                   on_log=None, validate=None) -> TransferModel:
    """Algorithm 1 on the given episodes; returns the trained modules and the loss history.

    ``validate(model) -> score``: called every ``skill_transfer.selection.every`` steps (and
    at the end) with the deployable model (the EMA weights); the best-scoring weights are
    returned (history ``val_step``, ``val_score``, ``selected_step``)."""
    if not episodes:
        raise ValueError("no episodes to train on")
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    all_s = np.concatenate([e.states for e in episodes], 0)
    mean = all_s.mean(0).astype(np.float32)
    std = all_s.std(0).astype(np.float32)
    std[std < 1e-3] = 1.0                                  # constant dims (absent objects)
    s_dim, a_dim, z_dim = all_s.shape[1], episodes[0].actions.shape[1], episodes[0].skills.shape[1]
    enc, dec, pol = build_modules(cfg, s_dim, a_dim, z_dim)
    de, st = cfg.dynamics_encoder, cfg.skill_transfer
    batcher = FlatBatcher([(e.states - mean) / std for e in episodes], [e.actions for e in episodes],
                          [e.skills for e in episodes], de.input_dims, de.subtraj_len, de.pair_strategy, de.pair_n,
                          executed=[e.actions if e.executed is None else e.executed for e in episodes])

    def on_score(step, score, best):
        log.info("skill transfer: step %d, validation score %.3f (best %.3f at step %d)", step, score, *best)
        if on_log:
            on_log({"step": step - 1, "val_score": score})

    select = Selection((enc, dec, pol), st.steps, ema=st.ema, every=st.selection.every, on_score=on_score,
                       validate=None if validate is None else
                       (lambda snap: validate(TransferModel(*snap, mean, std, cfg, {}))))

    def step_fn(step):
        b = {k: torch.as_tensor(v) for k, v in batcher.sample(st.batch_size, rng).items()}
        out = enc(b["tau"])
        loss_bc = F.mse_loss(pol(b["s"], b["z"], out.z_q), b["a"])
        loss = loss_bc + out.loss
        loss_con = loss_rec = torch.zeros(())
        if de.contrastive:
            pos = enc(b["tau_pos"])
            loss_con = paired_info_nce(out.z_q, pos.z_q, alpha=de.contrastive_alpha)
            loss = loss + loss_con + pos.loss
        if de.recon:
            h = out.z_q[:, None].expand(-1, de.subtraj_len, -1)
            err = (dec(b["rec_s"], b["rec_s1"], h) - b["rec_a"]).pow(2).mean(-1)
            m = b["rec_mask"].float()
            loss_rec = (err * m).sum() / m.sum().clamp(min=1.0)
            loss = loss + loss_rec

        def parts():   # the recorded steps only
            used = int((enc.vq.usage(out.indices) > 0).sum())   # 0 without quantization (indices -1)
            return {"step": step, "bc": loss_bc.item(), "con": loss_con.item(), "rec": loss_rec.item(),
                    "vq": out.loss.item(), "codes_used": used}

        return loss, parts

    curves = fit([(enc.parameters(), de.lr), (dec.parameters(), de.decoder.lr), (pol.parameters(), st.lr)],
                 step_fn, st.steps, "skill transfer (Alg. 1)", select=select, record_every=cfg.log_every,
                 on_record=None if on_log is None else (lambda row: on_log({k: row[k] for k in HISTORY})),
                 progress=progress)
    hist = {k: curves.get(k, []) for k in HISTORY}
    hist.update(select.finish())
    return TransferModel(enc, dec, pol, mean, std, cfg, hist)


@torch.no_grad()
def dynamics_codes(model: TransferModel, episodes: list[Episode], max_per_episode: int = 200,
                   seed: int = 0) -> list[np.ndarray]:
    """Code index (or continuous h) of psi_enc at sampled steps of each episode."""
    rng = np.random.default_rng(seed)
    out = []
    for e in episodes:
        S = model.norm(e.states).astype(np.float32)
        t = np.sort(rng.choice(len(S), size=min(max_per_episode, len(S)), replace=False))
        de = model.config.dynamics_encoder
        P = S[:, :de.input_dims]
        A = e.actions if e.executed is None else e.executed
        tau = torch.as_tensor(subtrajectories(P, A.astype(np.float32), t, de.subtraj_len))
        o = model.encoder(tau)
        idx = o.indices.cpu().numpy()
        out.append(idx if (idx >= 0).all() else o.z_q.cpu().numpy())   # index -1: h is continuous (vq: false)
    return out
