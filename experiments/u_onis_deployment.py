"""U-OnIS deployed as the evaluation deploys it (Algorithm ``deployment_uonis``: theta's codes,
Phi_dec's switching, ``evaluation.u_onis_codes``), measured on the VALIDATION split: the TRAIN
tasks, the validation seeds and the training dynamics (:func:`onis.evaluate.selection.validation_specs`),
language from the task's instruction, video from the validation demonstrations (``val_demos``).
The eval tasks and eval demonstrations are never read: this is where U-OnIS's training and
deployment options are chosen.

Needs the U-OnIS models of a run (``--models``: the pipeline's layout, or ``--u-onis`` etc. one by one):

    python experiments/u_onis_deployment.py --profile quick --models results --K 1 2 3 4 --episodes 24 \\
        --set evaluation.u_onis_codes=held
"""
from __future__ import annotations

import dataclasses
import os

from _common import load_cfg, parse, parser, score_rows, write_result


def main(argv=None) -> int:
    ap = parser(__doc__, "u_onis_deployment")
    ap.add_argument("--models", default="results", help="artifact root (default results/)")
    ap.add_argument("--u-onis", default=None, help="default <models>/skills/u_onis.pt")
    ap.add_argument("--decoder", default=None, help="default <models>/skills/decoder_u_onis.pt")
    ap.add_argument("--transfer", default=None, help="default <models>/dynamics/transfer_u_onis.pt")
    ap.add_argument("--backbone", default=None, help="default <models>/clip/backbone.json")
    ap.add_argument("--index", default=None, help="default <models>/data/index.json")
    ap.add_argument("--val-emb", default=None, help="default <models>/clip/emb_val_demos.h5")
    ap.add_argument("--modalities", nargs="+", default=["language", "video"])
    ap.add_argument("--K", type=int, nargs="+", default=[1, 2, 3, 4])
    ap.add_argument("--episodes", type=int, default=24, help="episodes per (K, modality)")
    a = parse(ap, argv)
    from onis import pipeline as pl
    from onis.constants import scene_of
    from onis.evaluate.agent import OnISAgent, eval_demo_source
    from onis.evaluate.demos import Demonstrations
    from onis.evaluate.harness import evaluate
    from onis.evaluate.selection import validation_specs
    from onis.evaluate.stage import env_kwargs

    cfg = load_cfg(a)

    def under(p: str) -> str:
        return os.path.join(a.models, os.path.relpath(p, "results"))

    paths = {"u_onis": a.u_onis or under(pl.U_ONIS_PT),
             "decoder": a.decoder or under(pl.SKILL_DECODER_PT.format(enc="u_onis")),
             "transfer": a.transfer or under(pl.TRANSFER_PT.format(enc="u_onis")),
             "backbone": a.backbone or under(pl.BACKBONE_JSON)}
    index = a.index or under("results/data/index.json")
    agent = OnISAgent("u_onis", paths["transfer"], evaluation=cfg.evaluation, skills=cfg.skills,
                      decoder=paths["decoder"], u_onis=paths["u_onis"], backbone=paths["backbone"],
                      scene=scene_of(cfg))
    demos = Demonstrations(index, a.val_emb or under("results/clip/emb_val_demos.h5"), kind="val_demos")
    sel = dataclasses.replace(cfg.skill_transfer.selection, K=list(a.K), episodes=a.episodes)
    specs = validation_specs(cfg, sel)
    rows = []
    for modality in a.modalities:
        res = evaluate(agent.policy(eval_demo_source(demos, modality)), specs, env_kwargs(cfg),
                       batch=int(cfg.evaluation.batch), progress=False)
        rows += score_rows(modality, res, a.K)
    demos.close()
    write_result(a, {"u_onis_codes": cfg.evaluation.u_onis_codes, "paths": paths, "rows": rows})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
