#!/usr/bin/env python
"""Image-encoder throughput of a CLIP backbone, fp32 vs bf16, in one process (ratios are
what transfers between machines).

    python benchmarks/bench_clip.py                               # the random tiny backbone
    python benchmarks/bench_clip.py --backbone results/clip/backbone.json --size 112
    python benchmarks/bench_clip.py --backbone '{"name": "domain", "path": "results/clip/domain.pt"}'
"""
from __future__ import annotations

import argparse
import json
import os
import time


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--backbone", default="random", help="name, backbone.json path, or a JSON spec")
    ap.add_argument("--size", type=int, default=112, help="input frame size (px), resized to the model's")
    ap.add_argument("--n", type=int, default=512, help="frames per measurement")
    ap.add_argument("--batch", type=int, default=256)
    ap.add_argument("--threads", type=int, default=int(os.environ.get("OMP_NUM_THREADS", "2")))
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--out", default=None, help="also write the result here (JSON)")
    a = ap.parse_args(argv)
    import numpy as np
    import torch

    torch.set_num_threads(a.threads)
    from onis.clip.backbone import load_backbone

    spec = json.loads(a.backbone) if a.backbone.strip().startswith("{") else a.backbone
    bb = load_backbone(spec)
    frames = np.random.default_rng(0).integers(0, 255, (a.n, a.size, a.size, 3), dtype=np.uint8)
    res = {}
    for prec in ("fp32", "bf16"):
        bb.precision = prec
        bb.encode_images(frames[: min(32, a.n)], batch=a.batch)  # warm-up (and the bf16 copy)
        best = float("inf")
        for _ in range(a.repeats):
            t0 = time.perf_counter()
            z = bb.encode_images(frames, batch=a.batch)
            best = min(best, time.perf_counter() - t0)
        res[prec] = {"img_per_s": a.n / best, "emb": z}
    cos = float((res["fp32"]["emb"] * res["bf16"]["emb"]).sum(1).mean())
    f32, b16 = res["fp32"]["img_per_s"], res["bf16"]["img_per_s"]
    print(f"backbone {bb.label()}  input {a.size}px -> {bb.image_size}px  threads {a.threads}  n={a.n}")
    print(f"fp32 {f32:8.1f} img/s   bf16 {b16:8.1f} img/s   bf16/fp32 = {b16 / f32:.2f}x   "
          f"mean cos(fp32, bf16) = {cos:.4f}")
    from _common import write_result

    write_result(a.out, "bench_clip", {"backbone": bb.label(), "input_size": a.size, "model_size": bb.image_size,
                                       "threads": a.threads, "n": a.n, "fp32_img_per_s": f32, "bf16_img_per_s": b16,
                                       "bf16_over_fp32": b16 / f32, "mean_cos_fp32_bf16": cos}, argv)


if __name__ == "__main__":
    main()
