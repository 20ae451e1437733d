"""``onis`` subcommands of the ``clip`` group: domain corpus, domain CLIP training, backbone
resolution, frame embeddings (registered through ``onis.cli.COMMAND_MODULES``)."""
from __future__ import annotations

import logging
import time

from onis.cli.base import arg, command, finish, short, tracked

log = logging.getLogger("onis")


@command("domain-corpus", "generate the domain CLIP corpus of single-subtask clips (own seeds)",
         arg("--out", required=True, help="output HDF5, e.g. results/clip/domain_corpus.h5"))
def cmd_domain_corpus(args, cfg):
    from onis.clip.domain import generate_corpus

    with tracked(args.stage, cfg, args, {"out": args.out}) as rec:
        stats = generate_corpus(cfg, args.out)
        log.info("domain-corpus: wrote %s: %s", args.out, short(stats))
        finish(rec, stats, args)
    return 0


@command("train-domain-clip", "pretrain the domain CLIP backbone on the corpus; zero-shot retrieval metrics",
         arg("--corpus", required=True, help="results/clip/domain_corpus.h5"),
         arg("--out", required=True, help="checkpoint, e.g. results/clip/domain.pt"),
         arg("--metrics", required=True, help="metrics JSON, e.g. results/clip/domain_metrics.json"))
def cmd_train_domain_clip(args, cfg):
    from onis.clip.domain import train_domain_clip

    with tracked(args.stage, cfg, args, {"out": args.out}) as rec:
        m = train_domain_clip(cfg, args.corpus, args.out, args.metrics, rec=rec)
        log.info("train-domain-clip: loss %.3f -> %.3f; held-out zero-shot retrieval: frame %.1f%%, "
                 "window %.1f%% (%d frames) in %.0fs", m["training"]["loss_first"], m["training"]["loss_last"],
                 100 * m["zero_shot_heldout_frame_accuracy"], 100 * m["zero_shot_heldout_window_accuracy"],
                 m["heldout"]["frames"], m["training"]["seconds"])
        finish(rec, None, args)
    return 0


@command("resolve-backbone", "decide the CLIP backbone (clip.backbone; auto: openai if its weights can be had, "
         "else domain) and write its record",
         arg("--domain", required=True, help="domain checkpoint, e.g. results/clip/domain.pt"),
         arg("--out", required=True, help="record JSON, e.g. results/clip/backbone.json"))
def cmd_resolve_backbone(args, cfg):
    from onis.clip.backbone import WeightsUnavailable, resolve_backbone
    from onis.utils.io import atomic_write_json

    c = cfg.get("clip")
    with tracked(args.stage, cfg, args, {"out": args.out}) as rec:
        try:
            r = resolve_backbone(c["backbone"], openai_path=c.get("openai_path"), domain_path=args.domain,
                                 hf_hub=c["openai_hf_hub"], model_name=c["openai_model"])
        except WeightsUnavailable as e:
            log.error("resolve-backbone: clip.backbone = openai: %s", e)
            return 2
        r["choice"] = c["backbone"]
        r["precision"] = c["precision"]
        atomic_write_json(args.out, r)
        rec.set_tag("backbone", r["name"])
        rec.set_tag("weights_sha256", r["weights_sha256"])
        log.info("resolve-backbone: %s (%s) -> %s", r["name"], r["resolved_from"], args.out)
        rec.log_artifact(args.out)
        finish(rec, {"embed_dim": r["embed_dim"], "image_size": r["image_size"]}, args)
    return 0


@command("embed-frames", "embed every frame of a dataset file with the resolved CLIP backbone",
         arg("--backbone", required=True, help="results/clip/backbone.json"),
         arg("--data", required=True, help="dataset HDF5, e.g. results/data/cfg0.h5"),
         arg("--out", required=True, help="output HDF5, e.g. results/clip/emb_cfg0.h5"),
         arg("--deployment-domain", action="store_true",
             help="the eval demonstrations' stage: re-render the frames in the domain params domain_shift "
                  "says, then corrupt them as video_noise says (both 'none' in the main run)"))
def cmd_embed_frames(args, cfg):
    from onis.clip.backbone import load_backbone
    from onis.clip.embed import embed_dataset

    t0 = time.time()
    with tracked(args.stage, cfg, args, {"out": args.out, "data": args.data}) as rec:
        bb = load_backbone(args.backbone, precision=cfg.get("clip.precision"))
        rec.set_tag("backbone", bb.name)
        rec.set_tag("weights_sha256", bb.weights_sha256)
        from onis.clip.embed import deployment_domain

        shift, noise = deployment_domain(cfg) if args.deployment_domain else (None, None)
        rec.set_tag("video_noise", "none" if noise is None else noise.kind)
        rec.set_tag("domain_shift", "none" if shift is None else "shifted")
        stats = embed_dataset(bb, args.data, args.out, batch=int(cfg.get("clip.embed_batch")), noise=noise,
                              visual_shift=shift, cfg=cfg)
        stats["seconds_total"] = time.time() - t0
        log.info("embed-frames: %s -> %s with %s: %s", args.data, args.out, bb.label(), short(stats))
        finish(rec, stats, args)
    return 0
