"""Checkpoints of Algorithm 1 in earlier layouts, read into the current one: the one place
where a stored name differs from a params key.

* a flat config of short names (``code_dim``, ``n_codes``, ``lr_enc``, ...) instead of the
  params sections ``dynamics_encoder`` / ``skill_transfer``;
* no ``skill_transfer.dynamics_embedding`` (pi_tr always read h);
* the recurrent layer of psi_enc stored as ``lstm.*`` (now ``rnn.*``: LSTM or GRU).
"""
from __future__ import annotations

# flat configs: checkpoint key -> (section, params key); the keys such checkpoints lack
# (their architecture was fixed: 3 FC, an LSTM, leaky ReLU) are filled with those values
_FLAT_KEYS = {"subtraj_len": ("de", "subtraj_len"), "batch_size": ("st", "batch_size"), "steps": ("st", "steps"),
                "hidden": ("de", "hidden"), "code_dim": ("de", "codebook_dim"), "n_codes": ("de", "codebook_size"),
                "dec_layers": ("dec", "n_layers"), "dec_hidden": ("dec", "hidden"), "tr_layers": ("st", "n_layers"),
                "tr_hidden": ("st", "hidden"), "lr_enc": ("de", "lr"), "lr_dec": ("dec", "lr"), "lr_tr": ("st", "lr"),
                "contrastive": ("de", "contrastive"), "vq": ("de", "vq"), "recon": ("de", "recon"),
                "pair_strategy": ("de", "pair_strategy"), "pair_n": ("de", "pair_n"),
                "encoder_dims": ("de", "input_dims"), "alpha": ("de", "contrastive_alpha")}


def _flat_config(flat: dict) -> dict:
    out = {"de": {"n_fc_layers": 3, "recurrent": "lstm", "activation": "leaky_relu"},
           "dec": {"activation": "leaky_relu"},
           "st": {"activation": "leaky_relu", "seed": 0, "ema": 0.0, "selection": {"every": 0, "episodes": 1, "K": [1]}}}
    for k, (sec, key) in _FLAT_KEYS.items():
        out[sec][key] = flat[k]
    out["de"]["batch_size"] = flat["batch_size"]
    return {"dynamics_encoder": {**out["de"], "decoder": out["dec"]}, "skill_transfer": out["st"],
            "seed": flat["seed"], "log_every": flat["log_every"]}


def upgrade_config(d: dict) -> dict:
    """A stored ``TransferConfig`` dict in the current layout (params names and sections)."""
    if "dynamics_encoder" not in d:
        d = _flat_config(d)
    return {**d, "skill_transfer": {"dynamics_embedding": True, **d["skill_transfer"]}}


def upgrade_encoder_state(state: dict) -> dict:
    """psi_enc's state dict with the recurrent layer under ``rnn.``."""
    return {k.replace("lstm.", "rnn.", 1) if k.startswith("lstm.") else k: v for k, v in state.items()}
