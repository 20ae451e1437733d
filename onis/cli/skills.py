"""``onis`` subcommands of the semantic-skill stages (group ``skills``).

Inputs are named flags (``onis.cli.base.INPUTS``; ``onis.pipeline`` renders each stage's inputs
as them): ``--index``, ``--backbone``, ``--emb``, ``--s-onis``, ``--u-onis``,
``--labels-<enc>``, ``--decoder-<enc>``.
"""

from __future__ import annotations

import logging

from onis.cli.base import ENCODER, arg, command, inputs, run_stage

log = logging.getLogger("onis")

_OUT = lambda what: arg("--out", required=True, help=what)  # noqa: E731


@command("train-s-onis", "S-OnIS: learn the language prompt theta_p on the annotated subset",
         *inputs("index", "backbone", "emb"), _OUT("output checkpoint, e.g. results/skills/s_onis.pt"))
def cmd_train_s_onis(args, cfg):
    from onis.skills import s_onis

    return run_stage(args, cfg, s_onis.run_stage)


@command("train-u-onis", "U-OnIS: train theta_v / theta_l (VQ) / f on the train data (episode instructions)",
         *inputs("index", "backbone", "emb"), _OUT("output checkpoint, e.g. results/skills/u_onis.pt"))
def cmd_train_u_onis(args, cfg):
    from onis.skills import u_onis

    return run_stage(args, cfg, u_onis.run_stage)


@command("label-skills", "assign the inferred skill and the skill-done label to every train step",
         ENCODER, *inputs("index", "s_onis", "u_onis", "emb"), _OUT("labels HDF5, e.g. results/skills/labels_s_onis.h5"))
def cmd_label_skills(args, cfg):
    from onis.skills import labels

    return run_stage(args, cfg, labels.run_stage, args.encoder)


@command("train-skill-decoder", "train the semantic skill decoder Phi_dec (BCE on skill-done labels)",
         ENCODER, *inputs("index", "labels_s_onis", "labels_u_onis"),
         _OUT("decoder checkpoint, e.g. results/skills/decoder_s_onis.pt"))
def cmd_train_skill_decoder(args, cfg):
    from onis.skills import decoder

    return run_stage(args, cfg, decoder.run_stage, args.encoder)


@command("eval-skills", "evaluate both skill encoders and decoders on the validation and eval demonstrations",
         *inputs("index", "emb", "backbone", "s_onis", "u_onis", "labels_u_onis", "decoder_s_onis", "decoder_u_onis"),
         _OUT("results JSON, e.g. results/skills/semantic_eval.json"))
def cmd_eval_skills(args, cfg):
    from onis.skills import evaluate

    return run_stage(args, cfg, evaluate.run_stage)


@command("finetune-prompt", "S-OnIS w/ fine-tune: tune theta_p on one annotated demonstration rendered in the "
         "deployment domain (params domain_shift, video_noise); z_L, which pi_tr knows, is kept",
         *inputs("index", "backbone", "s_onis"),
         _OUT("fine-tuned S-OnIS checkpoint, e.g. results/skills/s_onis_finetuned.pt"))
def cmd_finetune_prompt(args, cfg):
    from onis.skills import finetune

    return run_stage(args, cfg, finetune.run_stage)
