"""Training throughput of Algorithm 1, in one process (ratios, not absolute timings), on
quick-sized synthetic data (416 episodes, ~204k steps, 140-d states, 128-d skills):

1. batch assembly: the row-by-row reference (onis.dynamics.batching.reference_batch, the
   per-episode definition of a batch) against the vectorised FlatBatcher;
2. steps/s of the real training loop (onis.dynamics.train.train_transfer: sampling, the three
   modules, the EMA; setup excluded) against a bare loop of forward, backward and optimiser steps of the same
   modules on one pre-built batch (target: real >= 0.7x bare);
3. in that bare loop, the share of the recurrent layer of psi_enc (torch.profiler, self CPU
   time of the RNN ops over the total).

    python benchmarks/bench_transfer.py [--batch 512] [--steps 40] [--threads 1]
"""
from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np
import torch


def _data(n_eps=416, seed=0):
    from onis.dynamics.train import Episode

    rng = np.random.default_rng(seed)
    T = rng.integers(300, 680, size=n_eps)
    return [Episode(rng.normal(size=(t, 140)).astype(np.float32), rng.uniform(-1, 1, size=(t, 4)).astype(np.float32),
                    rng.normal(size=(t, 128)).astype(np.float32)) for t in T]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--batch", type=int, default=512)
    ap.add_argument("--steps", type=int, default=40)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--episodes", type=int, default=416, help="synthetic episodes (quick: 416)")
    ap.add_argument("--out", default=None, help="also write the result here (JSON)")
    a = ap.parse_args(argv)
    torch.set_num_threads(a.threads)
    import torch.nn.functional as F

    from onis.config import load_config
    from onis.dynamics.batching import FlatBatcher, reference_batch
    from onis.dynamics.train import TransferConfig, build_modules, train_transfer
    from onis.nn import paired_info_nce

    eps = _data(a.episodes)
    params = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "params.yaml")
    cfg = TransferConfig.from_config(load_config(params, "quick", overrides={
        "skill_transfer.batch_size": a.batch, "skill_transfer.steps": a.steps}), log_every=10 ** 9)
    de = cfg.dynamics_encoder
    S, A, Z = [e.states for e in eps], [e.actions for e in eps], [e.skills for e in eps]
    flat = FlatBatcher(S, A, Z, de.input_dims, de.subtraj_len, de.pair_strategy, de.pair_n)

    # 1. batch assembly
    rng = np.random.default_rng(1)
    draws = [flat.draw(a.batch, rng) for _ in range(5)]
    t0 = time.perf_counter()
    for d in draws:
        reference_batch(S, A, Z, de.input_dims, de.subtraj_len, d)
    t_ref = (time.perf_counter() - t0) / len(draws)
    t0 = time.perf_counter()
    for d in draws:
        flat.batch(d)
    t_flat = (time.perf_counter() - t0) / len(draws)

    # 2. the real loop against the bare loop (the real loop's setup -- normalisation, flat
    # copies, modules -- cancels in the difference of two run lengths)
    import dataclasses

    def run(n):
        c = dataclasses.replace(cfg, skill_transfer=dataclasses.replace(cfg.skill_transfer, steps=n))
        t0 = time.perf_counter()
        train_transfer(eps, c, progress=False)
        return time.perf_counter() - t0

    run(1)   # first use: torch imports its optimiser machinery (~5 s, once per process)
    real = a.steps / (run(2 * a.steps) - run(a.steps))
    enc, dec, pol = build_modules(cfg, 140, 4, 128)
    opts = [torch.optim.Adam(m.parameters(), lr=1e-4) for m in (enc, dec, pol)]
    b = {k: torch.from_numpy(v) for k, v in flat.sample(a.batch, np.random.default_rng(2)).items()}

    def bare_step():
        out = enc(b["tau"])
        pos = enc(b["tau_pos"])
        h = out.z_q[:, None].expand(-1, de.subtraj_len, -1)
        loss = F.mse_loss(pol(b["s"], b["z"], out.z_q), b["a"]) + out.loss + pos.loss \
            + paired_info_nce(out.z_q, pos.z_q, alpha=de.contrastive_alpha) \
            + ((dec(b["rec_s"], b["rec_s1"], h) - b["rec_a"]).pow(2).mean(-1) * b["rec_mask"].float()).mean()
        for o in opts:
            o.zero_grad(set_to_none=True)
        loss.backward()
        for o in opts:
            o.step()

    bare_step()
    t0 = time.perf_counter()
    for _ in range(a.steps):
        bare_step()
    bare = a.steps / (time.perf_counter() - t0)

    # 3. the recurrent layer's share of the bare step
    from torch.profiler import ProfilerActivity, profile

    with profile(activities=[ProfilerActivity.CPU]) as prof:
        for _ in range(5):
            bare_step()
    ev = prof.key_averages()
    total = sum(e.self_cpu_time_total for e in ev)
    rnn = sum(e.self_cpu_time_total for e in ev if any(k in e.key.lower() for k in ("lstm", "rnn", "gru")))
    print(f"batch {a.batch}, {sum(len(s) for s in S)} steps of data, {a.threads} thread(s)")
    print(f"1. batch assembly: reference {1e3 * t_ref:.1f} ms, flat {1e3 * t_flat:.1f} ms ({t_ref / t_flat:.1f}x)")
    print(f"2. steps/s: real loop {real:.2f}, bare loop {bare:.2f} (ratio {real / bare:.2f}; target >= 0.7)")
    print(f"3. recurrent layer: {100 * rnn / total:.1f}% of the bare step's self CPU time (target <= 25%)")
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from _common import write_result

    write_result(a.out, "bench_transfer", {
        "batch": a.batch, "steps": a.steps, "threads": a.threads, "data_steps": int(sum(len(s) for s in S)),
        "batch_ms_reference": 1e3 * t_ref, "batch_ms_flat": 1e3 * t_flat, "real_steps_per_s": real,
        "bare_steps_per_s": bare, "real_over_bare": real / bare, "rnn_share": rnn / total}, argv)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
