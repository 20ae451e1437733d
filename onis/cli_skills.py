"""``onis`` subcommands of the semantic-skill stages (group ``skills``).

Inputs are positional and recognised by their pipeline file names
(``onis.skills.common.classify_inputs``): ``index.json``, ``backbone.json``,
``emb_cfg<c>.h5`` / ``emb_annotated.h5`` / ``emb_eval_demos.h5``, ``s_onis.pt``,
``u_onis.pt``, ``labels_<enc>.h5``, ``decoder_<enc>.pt``.
"""

from __future__ import annotations

import logging

from onis.cli import _stage, arg, command

log = logging.getLogger("onis")

_ENC = arg("--encoder", required=True, choices=("s_onis", "u_onis"), help="skill sequence encoder")
_OUT = lambda what: arg("--out", required=True, help=what)  # noqa: E731
_IN = arg("inputs", nargs="+", help="input files (recognised by name)")


@command("train-s-onis", "S-OnIS: learn the language prompt theta_p on the annotated subset",
         _OUT("output checkpoint, e.g. results/skills/s_onis.pt"), _IN)
def cmd_train_s_onis(args, cfg):
    from onis.skills import s_onis

    return _stage("train_s_onis", args, cfg, s_onis.run_stage)


@command("train-u-onis", "U-OnIS: train theta_v / theta_l (VQ) / f on the train data (episode instructions)",
         _OUT("output checkpoint, e.g. results/skills/u_onis.pt"), _IN)
def cmd_train_u_onis(args, cfg):
    from onis.skills import u_onis

    return _stage("train_u_onis", args, cfg, u_onis.run_stage)


@command("label-skills", "assign the inferred skill and the skill-done label to every train step",
         _ENC, _OUT("labels HDF5, e.g. results/skills/labels_s_onis.h5"), _IN)
def cmd_label_skills(args, cfg):
    from onis.skills import labels

    return _stage(f"label_skills_{args.encoder}", args, cfg, labels.run_stage, args.encoder)


@command("train-skill-decoder", "train the semantic skill decoder Phi_dec (BCE on skill-done labels)",
         _ENC, _OUT("decoder checkpoint, e.g. results/skills/decoder_s_onis.pt"), _IN)
def cmd_train_skill_decoder(args, cfg):
    from onis.skills import decoder

    return _stage(f"train_skill_decoder_{args.encoder}", args, cfg, decoder.run_stage, args.encoder)


@command("eval-skills", "evaluate both skill encoders and decoders on the eval-task demonstrations",
         _OUT("results JSON, e.g. results/skills/semantic_eval.json"), _IN)
def cmd_eval_skills(args, cfg):
    from onis.skills import evaluate

    return _stage("eval_skills", args, cfg, evaluate.run_stage)
