"""Training-seed replicates of the headline chain (domain CLIP -> skills -> transfer -> OnIS
evaluation), for the between-seed spread of Tables 1/2.

A replicate is the pipeline's own jobs (``onis.pipeline``: the same commands Snakemake and
DVC run) with ``--set`` overrides of the training seeds (:data:`SEED_KEYS`) and every
output of the chain moved under ``results/seeds/seed<N>/`` (same relative layout); inputs
outside the chain (datasets, index, the domain corpus) are the main run's.  The
evaluation episodes (``evaluation.seed``) are the same, so replicates are paired.

    onis seeds --seeds 1 2 --cores 2       # after `snakemake -j2 all`; resumable

``onis report`` adds the table "Seed spread" when replicates exist.
"""
from __future__ import annotations

import logging
import os
import shlex
import subprocess
import time
from dataclasses import dataclass

log = logging.getLogger(__name__)

SEED_KEYS = ("clip.domain.seed", "skills.seed", "skill_transfer.seed")
ROOT = "results/seeds"
# the headline chain: every stage from the domain backbone to the OnIS evaluation
CHAIN = ("train_domain_clip", "resolve_backbone", "embed_frames", "embed_annotated", "embed_eval_demos",
         "embed_val_demos", "train_s_onis", "train_u_onis", "label_skills_s_onis", "label_skills_u_onis",
         "train_skill_decoder_s_onis", "train_skill_decoder_u_onis", "train_transfer_s_onis",
         "train_transfer_u_onis", "evaluate_s_onis_video", "evaluate_s_onis_language", "evaluate_u_onis_video",
         "evaluate_u_onis_language")


def seed_root(seed: int) -> str:
    return f"{ROOT}/seed{int(seed)}"


def _moved(path: str, root: str) -> str:
    return os.path.join(root, os.path.relpath(path, "results")).replace(os.sep, "/")


@dataclass(frozen=True)
class ReplicaJob:
    stage: str
    cmd: list
    inputs: tuple
    outs: tuple
    threads: int


def replica_jobs(pipe, seed: int, stages=CHAIN) -> list[ReplicaJob]:
    """The chain's jobs for training seed ``seed``, outputs under :func:`seed_root`."""
    from onis.pipeline import stage as get_stage

    root = seed_root(seed)
    jobs = [j for j in pipe.jobs() if j.stage in stages and j.cmd]
    moved = {o: _moved(o, root) for j in jobs for o in j.outs}
    moved.update({j.log: _moved(j.log, root) for j in jobs if j.log})
    sets = [a for k in SEED_KEYS for a in ("--set", f"{k}={int(seed)}")]
    out = []
    for j in jobs:
        toks = [moved.get(t, t) for t in shlex.split(j.cmd)]
        out.append(ReplicaJob(j.stage, toks + sets, tuple(moved.get(i, i) for i in j.inputs),
                              tuple(moved[o] for o in j.outs), get_stage(j.stage).threads))
    return out


def run_replicas(pipe, seeds, cores: int = 2, poll: float = 1.0) -> dict:
    """Run the replicas' jobs, ``cores`` threads at a time, each once its inputs exist;
    jobs whose outputs exist are skipped (outputs are written atomically)."""
    jobs = [j for s in seeds for j in replica_jobs(pipe, s)]
    pending = [j for j in jobs if not all(os.path.exists(o) for o in j.outs)]
    produced = {o for j in pending for o in j.outs}
    running: list[tuple[ReplicaJob, subprocess.Popen]] = []
    done, t0 = [], time.time()
    while pending or running:
        for j, p in list(running):
            if p.poll() is not None:
                running.remove((j, p))
                if p.returncode != 0:
                    for k, q in running:
                        q.terminate()
                    raise RuntimeError(f"onis seeds: {j.stage} failed (exit {p.returncode}): {shlex.join(j.cmd)}")
                done.append(j.stage)
                produced -= set(j.outs)
                log.info("seeds: %s done (%d left)", j.stage, len(pending) + len(running))
        used = sum(j.threads for j, _ in running)
        for j in list(pending):
            ready = not any(i in produced for i in j.inputs)
            if ready and (used + j.threads <= cores or not running):
                for o in j.outs:
                    os.makedirs(os.path.dirname(o) or ".", exist_ok=True)
                running.append((j, subprocess.Popen(j.cmd)))
                pending.remove(j)
                used += j.threads
        time.sleep(poll)
    return {"jobs": len(done), "skipped": len(jobs) - len(done), "seconds": time.time() - t0}


def replica_results(seeds_root: str = ROOT) -> dict[int, list[str]]:
    """{seed: [paths of its onis_*.json]} for the replicates found on disk."""
    out: dict[int, list[str]] = {}
    if not os.path.isdir(seeds_root):
        return out
    for d in sorted(os.listdir(seeds_root)):
        if d.startswith("seed") and d[4:].isdigit():
            ev = os.path.join(seeds_root, d, "eval")
            paths = sorted(os.path.join(ev, f) for f in os.listdir(ev) if f.startswith("onis_")) \
                if os.path.isdir(ev) else []
            if paths:   # a replicate counts once it has OnIS results
                out[int(d[4:])] = paths
    return out


SPREAD_JSON = f"{ROOT}/spread.json"


def spread(main_paths: list[str], seeds_root: str = ROOT) -> dict:
    """Per OnIS method, modality, K and level: the score of the main run (its training seeds
    as in params.yaml) and of every replicate, and their range."""
    import json

    runs = {"main": [p for p in main_paths if os.path.exists(p)]}
    runs.update({f"seed{s}": p for s, p in replica_results(seeds_root).items()})
    cells: dict = {}
    for run, paths in runs.items():
        for p in paths:
            with open(p) as f:
                r = json.load(f)
            for row in r["summary"]:
                key = f"{r['method']}|{r['modality']}|{row['K']}|{row['level']}"
                cells.setdefault(key, {})[run] = row["score"]
    rows = []
    for key, by_run in sorted(cells.items()):
        method, modality, K, level = key.split("|")
        v = list(by_run.values())
        rows.append({"method": method, "modality": modality, "K": int(K), "level": level, "runs": by_run,
                     "min": min(v), "max": max(v), "range": max(v) - min(v)})
    return {"runs": sorted(runs), "seed_keys": list(SEED_KEYS), "cells": rows}


def write_spread(main_paths: list[str], out: str = SPREAD_JSON) -> dict:
    from onis.utils.io import atomic_write_json

    res = spread(main_paths)
    atomic_write_json(out, res)
    return res
