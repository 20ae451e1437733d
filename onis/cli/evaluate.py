"""``onis`` subcommands of skill transfer, one-shot evaluation and imitation
(groups ``dynamics`` and ``evaluate``; ``onis imitate`` is the product's front door)."""

from __future__ import annotations

import logging
import sys

from onis.cli.base import ENCODER, arg, command, finish, inputs, run_stage, short, tracked
from onis.constants import ENCODERS, LEVELS, MODALITIES, SPEC_SETS, VIDEO_NOISE_KINDS, scene_of

log = logging.getLogger("onis")

MODALITY = arg("--modality", required=True, choices=MODALITIES, help="demonstration modality")
SPECS = arg("--specs", default="oneshot", choices=SPEC_SETS,
             help="episode set (onis.evaluate.stage.SPEC_SETS; default: the Tables 1/2 episodes)")


@command("train-transfer", "Algorithm 1: psi_enc + q, psi_dec and pi_tr on the skill-labelled train data",
         ENCODER, *inputs("index", "labels_s_onis", "labels_u_onis", "u_onis", "backbone"),
         arg("--out", required=True, help="checkpoint, e.g. results/dynamics/transfer_s_onis.pt"))
def cmd_train_transfer(args, cfg):
    from onis.dynamics import stage
    from onis.stage_io import stage_inputs

    inp = stage_inputs(args)
    if args.encoder not in inp.labels:
        raise SystemExit(f"onis train-transfer: needs --labels-{args.encoder.replace('_', '-')}")
    name = args.stage
    validate = None
    if cfg.skill_transfer.selection.every:
        from onis.evaluate.selection import rollout_validator

        validate = rollout_validator(cfg, args.encoder, inp.labels[args.encoder], inp.index,
                                     u_onis=inp.u_onis, backbone=inp.backbone)
    with tracked(name, cfg, args, {"out": args.out}) as rec:
        stats = stage.run_stage(cfg, args.encoder, inp.index, inp.labels[args.encoder], args.out, args.threads, rec,
                                validate)
        log.info("%s: wrote %s: %s", name, args.out, short(stats))
        finish(rec, stats, args)
    return 0


@command("evaluate", "one-shot imitation of the eval tasks (K x levels x episodes) by a trained agent",
         ENCODER, MODALITY, SPECS,
         *inputs("index", "emb", "backbone", "s_onis", "decoder_s_onis", "decoder_u_onis", "u_onis", "transfer_s_onis", "transfer_u_onis"),
         arg("--out", required=True, help="results JSON, e.g. results/eval/onis_s_onis_video.json"))
def cmd_evaluate(args, cfg):
    from onis.evaluate import stage
    from onis.stage_io import stage_inputs

    inp = stage_inputs(args)
    name = args.stage
    with tracked(name, cfg, args, {"out": args.out}) as rec:
        stats = stage.run_stage(cfg, args.encoder, args.modality, inp, args.out, args.threads, rec, args.specs)
        log.info("%s: wrote %s: %s", name, args.out, short(stats))
        rec.log_artifact(args.out)
        finish(rec, stats, args)
    return 0


@command("evaluate-ceiling", "the ceiling: the encoder's pi_tr given the TRUE skill at every step, on the Tables 1/2 episodes",
         ENCODER, *inputs("index", "s_onis", "decoder_s_onis", "u_onis", "labels_u_onis", "transfer_s_onis",
                       "transfer_u_onis"),
         arg("--out", required=True, help="results JSON, e.g. results/eval/ceiling_s_onis.json"))
def cmd_evaluate_ceiling(args, cfg):
    from onis.evaluate import stage

    return run_stage(args, cfg, stage.run_ceiling, args.encoder)


@command("rollout-gallery", "GIFs of S-OnIS rollouts: the first success and failure of each K of Table 1's run",
         *inputs("index", "emb", "s_onis", "decoder_s_onis", "transfer_s_onis"),
         arg("--results", required=True, help="Table 1's S-OnIS run, e.g. results/eval/onis_s_onis_video.json"),
         arg("--out", required=True, help="manifest JSON, e.g. paper_figures/gallery.json (the GIFs go beside it)"))
def cmd_rollout_gallery(args, cfg):
    from onis.evaluate import gallery

    return run_stage(args, cfg, gallery.run_stage, args.results)


@command("embedding-maps", "points of the semantic-space maps (fig:an1, fig:tsne-feat-appendix): video "
         "demonstrations, the S-OnIS rollouts imitating them, the dataset's skills",
         *inputs("index", "emb", "backbone", "s_onis", "decoder_s_onis", "transfer_s_onis"),
         arg("--out", required=True, help="the maps' points JSON, e.g. results/eval/embedding_maps.json"))
def cmd_embedding_maps(args, cfg):
    from onis.evaluate import embedding_maps

    return run_stage(args, cfg, embedding_maps.run_stage)


@command("imitate", "run the trained agent from ONE demonstration (instruction or video); write an .mp4 + trace",
         arg("--instruction", default=None, help='e.g. "slide the puck, then open the door"'),
         arg("--video", default=None, help="demonstration video (.mp4, .gif, or .npy/.npz frames (N,H,W,3))"),
         arg("--encoder", default="s_onis", choices=ENCODERS, help="skill encoder (default s_onis)"),
         arg("--task", default=None, help="the environment's subtasks (default: those of the demonstration)"),
         arg("--level", default="stationary", choices=LEVELS,
             help="non-stationarity level"),
         arg("--m", type=float, default=None, help="override the dynamics offset m"),
         arg("--seed", type=int, default=0, help="episode seed"),
         arg("--models", default="results", help="artifact root (default results/: results/dynamics, skills, clip)"),
         arg("--video-stride", type=int, default=None, help="env steps per video frame (default data.frame_stride)"),
         arg("--size", type=int, default=224, help="rendered frame size"),
         arg("--noise", default="none", choices=VIDEO_NOISE_KINDS,
             help="corrupt the video demonstration first (noisyvisual; settings: params video_noise)"),
         arg("--finetuned-prompt", action="store_true",
             help="S-OnIS with the prompt of `onis finetune-prompt` (skills/s_onis_finetuned.pt under --models)"),
         arg("--out", required=True, help="output .mp4"),
         arg("--trace", default=None, help="per-step trace (JSON lines; default <out>.trace.jsonl)"),
         stage=None)
def cmd_imitate(args, cfg):
    import os

    from onis import pipeline as pl
    from onis.clip.word_knowledge import instruction_rewriter
    from onis.data.instructions import UnknownInstructionError
    from onis.evaluate.agent import ModelNotTrained, OnISAgent
    from onis.evaluate.imitate import BadInput, imitate

    def under(p: str) -> str:  # the pipeline's artifact path, with results/ -> --models
        return os.path.join(args.models, os.path.relpath(p, "results"))

    s_onis = pl.S_ONIS_FINETUNED_PT if args.finetuned_prompt else pl.S_ONIS_PT
    paths = {"transfer": under(pl.TRANSFER_PT.format(enc=args.encoder)), "s_onis": under(s_onis),
             "decoder": under(pl.SKILL_DECODER_PT.format(enc=args.encoder)), "u_onis": under(pl.U_ONIS_PT),
             "backbone": under(pl.BACKBONE_JSON)}
    try:
        agent = OnISAgent(args.encoder, paths["transfer"], evaluation=cfg.evaluation, skills=cfg.skills,
                          s_onis=paths["s_onis"], decoder=paths["decoder"], u_onis=paths["u_onis"],
                          backbone=paths["backbone"], scene=scene_of(cfg))
        res = imitate(cfg, agent, instruction=args.instruction, video=args.video, task=args.task, level=args.level,
                      m=args.m, seed=args.seed, out=args.out, trace_path=args.trace, video_stride=args.video_stride,
                      render_size=args.size, noise=args.noise,
                      rewrite=instruction_rewriter(cfg.word_knowledge, paths["backbone"]) if args.instruction else None)
    except (ModelNotTrained, BadInput, UnknownInstructionError) as e:
        print(f"onis imitate: {e}", file=sys.stderr)
        return 2
    print(f"task {res.subtasks}: {res.completed}/{len(res.subtasks)} subtasks in order in {res.steps} steps "
          f"(skills {res.skills}); video {res.video}, trace {res.trace}")
    return 0
