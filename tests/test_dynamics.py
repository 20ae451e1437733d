"""Dynamics encoder, samplers and Algorithm 1 (building blocks)."""
from __future__ import annotations

import numpy as np
import pytest
import torch

from onis.dynamics.dynamics_encoder import DynamicsEncoder
from onis.dynamics.sampling import PairSampler, subtrajectories
from conftest import transfer_config
from onis.dynamics.train import Episode, load_model, train_transfer


@pytest.mark.parametrize("strategy,n", [("fixed", 1), ("fixed", 10), ("random", 10), ("episode", 10)])
def test_positive_pairs_are_within_the_stated_offsets(strategy, n):
    rng = np.random.default_rng(0)
    T = 200
    t = rng.integers(0, T, size=5000)
    k = PairSampler(strategy, n).partner(t, T, rng)
    assert np.all(k != t) and np.all((0 <= k) & (k < T))
    if strategy == "fixed":
        assert set(np.abs(k - t)) == {n}
    elif strategy == "random":
        assert np.abs(k - t).max() <= n and len(set(np.abs(k - t))) == n
    else:
        assert np.abs(k - t).max() > T // 2


def test_bad_strategy_named():
    with pytest.raises(ValueError, match=r"unknown positive-pair strategy 'near'; choose one of"):
        PairSampler("near")


def test_subtrajectory_is_the_h0_steps_before_t_with_padding():
    s = np.arange(20, dtype=float).reshape(10, 2)
    a = np.arange(10, dtype=float)[:, None] + 100
    tau = subtrajectories(s, a, np.array([0, 5]), 3)
    np.testing.assert_array_equal(tau[1, :, :2], s[2:5])
    np.testing.assert_array_equal(tau[1, :, 2], a[2:5, 0])
    np.testing.assert_array_equal(tau[0, :, :2], np.repeat(s[:1], 3, 0))      # padding
    assert not tau[0, :, 2].any()


def test_vq_switch_removes_quantization():
    torch.manual_seed(0)
    tau = torch.randn(16, 3, 8)
    on, off = DynamicsEncoder(4, 4, vq=True), DynamicsEncoder(4, 4, vq=False)
    off.load_state_dict(on.state_dict())
    z_on, z_off = on(tau), off(tau)
    assert len(torch.unique(z_on.z_q, dim=0)) <= 20 and (z_on.indices >= 0).all()
    torch.testing.assert_close(z_off.z_q, off.continuous(tau))                 # identity
    assert (z_off.indices == -1).all() and float(z_off.loss) == 0.0


def _episodes(n=6, T=60, seed=0):
    """Synthetic episodes whose hand moves by (a + w) like the env: w differs per episode."""
    rng = np.random.default_rng(seed)
    eps = []
    for i in range(n):
        w = (-0.3, 0.3)[i % 2]
        a = rng.uniform(-1, 1, size=(T, 4)).astype(np.float32)
        s = np.zeros((T, 10), np.float32)
        for t in range(1, T):
            s[t, :3] = s[t - 1, :3] + (a[t - 1, :3] + w) / 10
        z = np.tile(np.eye(2, dtype=np.float32)[i % 2], (T, 1))
        eps.append(Episode(s, a, z))
    return eps


def test_algorithm1_losses_fall_and_model_reloads():
    torch.set_num_threads(1)
    cfg = transfer_config(steps=120, batch_size=64, log_every=20, lr=1e-3,
                          **{"dynamics_encoder.decoder.lr": 1e-3})
    model = train_transfer(_episodes(), cfg, progress=False)
    h = model.history
    assert h["bc"][-1] < h["bc"][0] and h["rec"][-1] < h["rec"][0]
    again = load_model(model.state_dict())
    tau = torch.randn(5, 3, cfg.dynamics_encoder.input_dims + 4)
    torch.testing.assert_close(again.encoder(tau).z_q, model.encoder(tau).z_q)


def test_legacy_checkpoints_load_with_their_hard_coded_architecture():
    """A checkpoint from before the params names (flat renamed config, ``lstm.*`` keys)
    loads into the same modules and gives the same codes and actions."""
    torch.set_num_threads(1)
    cfg = transfer_config(steps=2, batch_size=16)
    model = train_transfer(_episodes(), cfg, progress=False)
    blob = model.state_dict()
    de, st = cfg.dynamics_encoder, cfg.skill_transfer
    blob["config"] = {"subtraj_len": de.subtraj_len, "batch_size": st.batch_size, "steps": st.steps,
                      "hidden": de.hidden, "code_dim": de.codebook_dim, "n_codes": de.codebook_size,
                      "dec_layers": de.decoder.n_layers, "dec_hidden": de.decoder.hidden, "tr_layers": st.n_layers,
                      "tr_hidden": st.hidden, "lr_enc": de.lr, "lr_dec": de.decoder.lr, "lr_tr": st.lr,
                      "contrastive": de.contrastive, "vq": de.vq, "recon": de.recon, "pair_strategy": de.pair_strategy,
                      "pair_n": de.pair_n, "encoder_dims": de.input_dims, "alpha": de.contrastive_alpha, "seed": 0,
                      "log_every": 50}
    blob["encoder"] = {k.replace("rnn.", "lstm.", 1): v for k, v in blob["encoder"].items()}
    again = load_model(blob)
    import dataclasses

    # the old flat config had one batch size (pi_tr's)
    assert again.config.dynamics_encoder == dataclasses.replace(de, batch_size=st.batch_size)
    assert again.config.skill_transfer.n_layers == st.n_layers
    tau = torch.randn(5, 3, de.input_dims + 4)
    torch.testing.assert_close(again.encoder(tau).z_q, model.encoder(tau).z_q)


def test_recurrent_and_fc_layers_follow_the_params():
    cfg = transfer_config(**{"dynamics_encoder.recurrent": "gru", "dynamics_encoder.n_fc_layers": 4})
    from onis.dynamics.train import build_modules

    enc, _, _ = build_modules(cfg, 10, 4, 2)
    assert isinstance(enc.rnn, torch.nn.GRU)
    assert sum(isinstance(m, torch.nn.Linear) for m in enc.modules()) == 4
    assert enc(torch.randn(3, 3, cfg.dynamics_encoder.input_dims + 4)).z_q.shape == (3, 10)


def test_ablation_switches_drop_their_losses():
    torch.set_num_threads(1)
    cfg = transfer_config(steps=5, batch_size=32, log_every=1,
                          **{f"dynamics_encoder.{k}": False for k in ("contrastive", "recon", "vq")})
    h = train_transfer(_episodes(), cfg, progress=False).history
    assert set(h["con"]) == {0.0} and set(h["rec"]) == {0.0} and set(h["vq"]) == {0.0}


def test_the_model_is_the_ema_of_the_weights():
    torch.set_num_threads(1)
    plain = train_transfer(_episodes(), transfer_config(steps=30, batch_size=16, ema=0.0), progress=False)
    ema = train_transfer(_episodes(), transfer_config(steps=30, batch_size=16, ema=0.9), progress=False)
    # the same training run (same seed, same batches), different deployed weights
    assert plain.history["bc"] == ema.history["bc"]
    w0, w1 = plain.policy.net.net[0].weight, ema.policy.net.net[0].weight
    assert not torch.allclose(w0, w1)
    from onis.train import ema_update

    f = ema_update(0.999)   # warm-up: early updates move the average most of the way (decay 0.1 at n = 0)
    assert torch.equal(f(torch.zeros(2), torch.ones(2), 0), torch.full((2,), 0.9))


def test_rollout_selection_keeps_the_best_validated_weights():
    torch.set_num_threads(1)
    over = {"skill_transfer.selection.every": 10}
    scores = iter([0.2, 0.9, 0.1])
    seen = []

    def validate(model):
        seen.append(model.policy.net.net[0].weight.detach().clone())
        return next(scores)

    sel = train_transfer(_episodes(), transfer_config(steps=30, batch_size=16, ema=0.9, **over), progress=False,
                         validate=validate)
    assert sel.history["val_step"] == [10, 20, 30] and sel.history["selected_step"] == 20
    # the deployed weights are those validated at step 20 = a 20-step run's (same seed, same batches)
    short = train_transfer(_episodes(), transfer_config(steps=20, batch_size=16, ema=0.9), progress=False)
    torch.testing.assert_close(sel.policy.net.net[0].weight, seen[1])
    torch.testing.assert_close(sel.policy.net.net[0].weight, short.policy.net.net[0].weight)
