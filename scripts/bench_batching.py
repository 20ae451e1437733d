"""Batch assembly of Algorithm 1: the per-episode loop (onis.dynamics.train._Batcher) against
the flat, vectorised FlatBatcher, on quick-sized synthetic data (416 episodes, ~204k steps,
140-d states, 128-d skills), batch 512, in one process (ratios, not absolute timings)."""
from __future__ import annotations

import time

import numpy as np

from onis.dynamics.batching import FlatBatcher
from onis.dynamics.train import Episode, TransferConfig, _Batcher


def main(n_eps=416, batch=512, reps=20):
    rng = np.random.default_rng(0)
    T = rng.integers(300, 680, size=n_eps)
    eps = [Episode(rng.normal(size=(t, 140)).astype(np.float32), rng.normal(size=(t, 4)).astype(np.float32),
                   rng.normal(size=(t, 128)).astype(np.float32)) for t in T]
    from onis.config import load_config

    cfg = TransferConfig.from_config(load_config("params.yaml", "quick", overrides={"skill_transfer.batch_size": batch}))
    de = cfg.dynamics_encoder
    mean, std = np.zeros(140, np.float32), np.ones(140, np.float32)
    old = _Batcher(eps, cfg, mean, std)
    new = FlatBatcher([e.states for e in eps], [e.actions for e in eps], [e.skills for e in eps],
                      de.input_dims, de.subtraj_len, de.pair_strategy, de.pair_n)
    res = {}
    for name, fn in (("loop", lambda r: old.sample(r)), ("flat", lambda r: new.sample(batch, r))):
        r = np.random.default_rng(1)
        fn(r)
        t0 = time.perf_counter()
        for _ in range(reps):
            fn(r)
        res[name] = (time.perf_counter() - t0) / reps
    print(f"{sum(T)} steps, batch {batch}: loop {1e3 * res['loop']:.1f} ms, flat {1e3 * res['flat']:.1f} ms "
          f"per batch ({res['loop'] / res['flat']:.1f}x)")


if __name__ == "__main__":
    main()
