"""The vectorised batch sampler of Algorithm 1 yields exactly the windows of the row-by-row
reference (seeded), and its draws follow the pair rules."""
from __future__ import annotations

import numpy as np
import pytest

from onis.dynamics.batching import FlatBatcher, reference_batch


def _episodes(seed=0, n=7):
    rng = np.random.default_rng(seed)
    T = rng.integers(12, 40, size=n)
    S = [rng.normal(size=(t, 9)).astype(np.float32) for t in T]
    A = [rng.normal(size=(t, 4)).astype(np.float32) for t in T]
    Z = [rng.normal(size=(t, 5)).astype(np.float32) for t in T]
    return S, A, Z


@pytest.mark.parametrize("strategy, n", [("episode", 10), ("random", 3), ("fixed", 5)])
def test_flat_batches_equal_the_reference(strategy, n):
    S, A, Z = _episodes()
    fb = FlatBatcher(S, A, Z, encoder_dims=4, h0=3, strategy=strategy, n=n)
    d = fb.draw(512, np.random.default_rng(1))
    got, want = fb.batch(d), reference_batch(S, A, Z, 4, 3, d)
    assert set(got) == set(want)
    for k in want:
        np.testing.assert_array_equal(got[k], want[k], err_msg=k)
    # the draws: partners in the episode, never the step itself, within N for random / fixed
    T = fb.lengths[d.episode]
    assert np.all((d.t >= 0) & (d.t < T) & (d.t_pos >= 0) & (d.t_pos < T) & (d.t_pos != d.t))
    if strategy != "episode":
        assert np.all(np.abs(d.t_pos - d.t) <= n)
    # episodes are drawn in proportion to their length (every step equally likely)
    big = fb.draw(200_000, np.random.default_rng(2))
    freq = np.bincount(big.episode, minlength=len(S)) / 200_000
    np.testing.assert_allclose(freq, fb.p, atol=0.006)


def test_tau_and_reconstruction_read_the_executed_actions():
    """DART data: psi_enc's tau and psi_dec's targets hold the EXECUTED actions (what moved the
    arm), pi_tr's label ``a`` the recorded expert action."""
    S, A, Z = _episodes()
    X = [a + 0.5 for a in A]
    fb = FlatBatcher(S, A, Z, encoder_dims=4, h0=3, executed=X)
    d = fb.draw(256, np.random.default_rng(3))
    got, want = fb.batch(d), reference_batch(S, A, Z, 4, 3, d, executed=X)
    for k in want:
        np.testing.assert_array_equal(got[k], want[k], err_msg=k)
    clean = reference_batch(S, A, Z, 4, 3, d)
    np.testing.assert_array_equal(got["a"], clean["a"])
    assert not np.array_equal(got["tau"], clean["tau"]) and not np.array_equal(got["rec_a"], clean["rec_a"])
    inside = clean["rec_mask"]
    np.testing.assert_allclose(got["rec_a"][inside], clean["rec_a"][inside] + 0.5, atol=1e-6)


def test_same_seed_same_batch_and_the_check_bites():
    S, A, Z = _episodes()
    fb = FlatBatcher(S, A, Z, encoder_dims=4, h0=3)
    a, b = fb.sample(64, np.random.default_rng(5)), fb.sample(64, np.random.default_rng(5))
    assert all(np.array_equal(a[k], b[k]) for k in a)
    d = fb.draw(64, np.random.default_rng(6))
    fb.offsets = np.concatenate([[0], fb.offsets[1:] - 1])   # an off-by-one in the index arithmetic
    assert not np.array_equal(fb.batch(d)["tau"], reference_batch(S, A, Z, 4, 3, d)["tau"])
