"""Variants as data: a variant is a name plus params overrides (and the stages whose
results it wants); :func:`onis.pipeline.expand_variants` turns each into stages.

A variant's stages are copies of the main stages that its overrides reach: every stage
that reads an overridden key (its ``params``), and every stage downstream of one, up to
the variant's ``targets``.  Every other input is the main run's artifact (reused, never
recomputed).  A copy is named ``<stage>__<variant>``, writes under the variant's ``root``
(same layout as ``results/``) and passes the overrides to its command as
``--set KEY=VALUE`` (validated like params.yaml, part of the params hash, an MLflow tag).
Snakemake and DVC get the same copies.

Adding a variant is one entry in :data:`VARIANTS` below, e.g.::

    Variant("with_vq", {"dynamics_encoder.vq": True}, targets=ONIS_EVALS, group="ablations")

``group`` is the aggregate target the variant's results join (``ablations``, ``seeds``);
``profiles`` limits where it is expanded (e.g. not in the CI's ``tiny`` run).  An ablation
also names its ``table`` (a key of :data:`ABLATION_TABLES`, the paper's table label) and its
column ``label`` there; the report (:mod:`onis.report.ablations`) puts it beside the main
model, paired episode by episode (same evaluation seeds).
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any, Mapping

from onis.baselines.registry import BASELINES, UNSEEN_BASELINES
from onis.constants import ENCODERS, MODALITIES, SCENE_SUBTASKS

# every training seed of the main tables' methods: the domain CLIP, the skills, skill transfer, the baselines
SEED_KEYS: tuple[str, ...] = ("clip.domain.seed", "skills.seed", "skill_transfer.seed", "baselines.seed")
# the OnIS one-shot evaluation stages (Tables 1/2)
ONIS_EVALS: tuple[str, ...] = tuple(f"evaluate_{e}_{m}" for e in ENCODERS for m in MODALITIES)
# every evaluation behind a cell of Tables 1/2, tbl:multi_dt, table:language_stationary and the ceiling
TABLE_EVALS: tuple[str, ...] = (
    ONIS_EVALS
    + tuple(f"evaluate_{b.eval_name}_{m}" for b in BASELINES.values() for m in b.modalities)
    + tuple(f"evaluate_unseen_{n}_language" for n in (*ENCODERS, *(BASELINES[b].eval_name for b in UNSEEN_BASELINES)))
    + tuple(f"evaluate_ceiling_{e}" for e in ENCODERS))
# the paper's own model (h vector-quantized): an ablation variant whose S-OnIS results are also a
# column of Tables 1/2, beside our main model (dynamics_encoder.vq: false)
PAPER_MODEL: tuple[str, str] = ("with_vq", "S-OnIS w/ VQ")


@dataclass(frozen=True)
class Variant:
    name: str
    overrides: Mapping[str, Any]
    targets: tuple[str, ...] = ()            # main stages whose variant results are wanted (() = all reached)
    group: str = "ablations"                 # aggregate stage the results join
    root: str | None = None                  # output root (default results/variants/<name>)
    profiles: tuple[str, ...] | None = None  # profiles it is expanded in (None: every profile)
    doc: str = ""
    table: str | None = None                 # ablations: the table it is a column of (ABLATION_TABLES)
    label: str | None = None                 # ablations: its column label there
    # overrides of one profile on top of ``overrides`` (sizes that differ between tiny, quick and paper)
    profile_overrides: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    sets: tuple[str, ...] = field(init=False, default=())

    def __post_init__(self):
        if not self.name.isidentifier() or "__" in self.name:
            raise ValueError(f"variant {self.name!r}: the name must be an identifier without '__'")
        if not self.overrides:
            raise ValueError(f"variant {self.name}: no overrides")
        if (self.table is None) != (self.label is None) or (self.table is not None and self.table not in ABLATION_TABLES):
            raise ValueError(f"variant {self.name}: an ablation names both its table (one of "
                             f"{sorted(ABLATION_TABLES)}) and its column label")
        object.__setattr__(self, "sets", tuple(f"{k}={_yaml_value(v)}" for k, v in self.overrides.items()))

    @property
    def out_root(self) -> str:
        return self.root or f"results/variants/{self.name}"

    def in_profile(self, profile: str) -> bool:
        return self.profiles is None or profile in self.profiles

    def for_profile(self, profile: str | None) -> "Variant":
        """The variant with ``profile``'s own overrides merged in (itself where it has none)."""
        extra = self.profile_overrides.get(profile or "", {})
        if not extra:
            return self
        return replace(self, overrides={**self.overrides, **extra}, profile_overrides={})


def _yaml_value(v: Any) -> str:
    """The override's value as ``--set`` parses it (YAML)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float, str)):
        return str(v)
    import json

    return json.dumps(v)


def seed_variant(seed: int) -> Variant:
    """A training-seed replicate of every method of the main tables, on the same evaluation
    episodes as the main run; its results join the cells (the report's mean over seeds and
    two-level interval) and the "Seed spread" table."""
    return Variant(f"seed{seed}", {k: int(seed) for k in SEED_KEYS}, targets=TABLE_EVALS, group="seeds",
                   root=f"results/seeds/seed{seed}", profiles=("quick", "paper"),
                   doc=f"training seed {seed} of the domain CLIP, the skills, skill transfer and the baselines")


# the ablation tables: paper label -> the main model's column label there (the main run IS that
# column: Random+-T pairs, contrast and reconstruction on, h continuous, pi_tr reads h)
ABLATION_TABLES: dict[str, str] = {
    "temporal_contrastive": "Random±T",
    # ours: the main model's h is continuous (dynamics_encoder.vq: false; docs/experiments.md,
    # "Averaging does not extrapolate; a continuous h does"), so it is the paper's "w/ Contra, wo/ VQ" column and the paper's main model a variant
    "ablation_contrastive": "w/ Contra, wo/ VQ",
    # rows are the variants here, columns the methods (onis.report.use_cases)
    "noisyvisual": "No noise",
    "novellanguage": "Seen instruction",
    # rows: the number of annotated episodes; columns: K (the main model reads every annotated episode)
    "prompt_sample_efficiency": "all annotated",
    # rows: the render domain x noise level; columns: S-OnIS without / with the prompt fine-tune
    "realworld_noisy_finetune": "No shift",
    # rows: the modality; columns: K = 1..10 -- the variant's own scene, so no column of the main model
    "long_horizon": "",
}
# S-OnIS from language instructions: Tables 1/2's episodes, and table:language_stationary's
_LANGUAGE = ("evaluate_s_onis_language",)
_LANGUAGE_UNSEEN = _LANGUAGE + ("evaluate_unseen_s_onis_language",)


def ablation(name: str, overrides: Mapping[str, Any], table: str, label: str, targets: tuple[str, ...],
             doc: str) -> Variant:
    return Variant(name, overrides, targets=targets, group="ablations", table=table, label=label, doc=doc)


def _pairs(name: str, strategy: str, n: int, label: str) -> Variant:
    return ablation(name, {"dynamics_encoder.pair_strategy": strategy, "dynamics_encoder.pair_n": n},
                    "temporal_contrastive", label, _LANGUAGE_UNSEEN,
                    f"psi_enc's positive pairs {label} (the main model: Random±T, pairs anywhere in the episode)")


# noisyvisual: the video methods of Table 1 at K = 4 (the paper's "4-stage tasks")
NOISY_VIDEO_EVALS: tuple[str, ...] = ("evaluate_spirl_video", "evaluate_bcz_video", "evaluate_u_onis_video",
                                      "evaluate_s_onis_video")


def _noisy(kind: str, label: str) -> Variant:
    return ablation(f"noisy_{kind}", {"video_noise.kind": kind, "evaluation.K": [4]}, "noisyvisual", label,
                    NOISY_VIDEO_EVALS, f"the eval video demonstrations corrupted by {label.lower()} "
                    "(onis.clip.noise); Table 1's K = 4 episodes, every video method")


# table:novellanguage: U-OnIS and S-OnIS from rephrased instructions (Table 2's episodes)
NOVEL_LANGUAGE_EVALS: tuple[str, ...] = ("evaluate_u_onis_language", "evaluate_s_onis_language")


WORD_KNOWLEDGE_LABELS = {"wordllama": "WordLlama"}   # the row label of each word_knowledge.kind


def _rephrased(variant: str, label: str, word_knowledge: str = "none") -> Variant:
    over: dict[str, Any] = {"evaluation.instruction_variant": variant}
    name, doc = f"instr_{variant}", ""
    if word_knowledge != "none":   # the same rephrasing read with pretrained word knowledge (ours)
        over["word_knowledge.kind"] = word_knowledge
        name, label = f"{name}_{word_knowledge}", f"{label} + {WORD_KNOWLEDGE_LABELS[word_knowledge]}"
        doc = f"; each out-of-vocabulary word mapped by {word_knowledge} (onis.clip.word_knowledge)"
    return ablation(name, over, "novellanguage", label, NOVEL_LANGUAGE_EVALS,
                    f"the eval instructions rephrased: {label.lower()} (onis.data.instructions.REPHRASINGS, never in "
                    f"training){doc}")


# fig:prompt_sample_efficiency: S-OnIS's prompt from the first n annotated episodes, everything
# downstream retrained; from video demonstrations (the prompt is what maps a video to a skill)
def _annotations(n: int, profiles: tuple[str, ...] | None = None) -> Variant:
    return Variant(f"annot{n}", {"skills.s_onis.annotations": n}, targets=("evaluate_s_onis_video",),
                   group="ablations", table="prompt_sample_efficiency", label=str(n), profiles=profiles,
                   doc=f"theta_p from the first {n} annotated episodes (loss:prompt); labels, Phi_dec, pi_tr retrained")


# tbl: realworld_noisy_finetune, a stand-in: S-OnIS from the eval video demonstrations re-rendered in a
# shifted visual domain (params domain_shift) at three noise levels, without and with the prompt
# fine-tuned on one annotated demonstration in that domain; stationary dynamics (the real-world videos
# are about the demonstration, not the dynamics), Table 1's episodes otherwise
REALWORLD_EVALS: tuple[str, ...] = ("evaluate_s_onis_video", "evaluate_s_onis_video_finetuned")
# "noisy": every corruption of noisyvisual at the paper's settings; "very noisy": each setting doubled
NOISE_LEVELS: dict[str, dict[str, Any]] = {
    "clean": {},
    "noisy": {"video_noise.kind": "combined"},
    "very_noisy": {"video_noise.kind": "combined", "video_noise.brightness": 0.2, "video_noise.contrast": 0.2,
                   "video_noise.saturation": 0.2, "video_noise.hue": 0.05, "video_noise.gaussian_variance": [2.0, 20.0],
                   "video_noise.cutout_squares": 32},
}


def _shifted(level: str, label: str) -> Variant:
    return ablation(f"shift_{level}", {"domain_shift.kind": "shifted", "evaluation.levels": ["stationary"],
                                       **NOISE_LEVELS[level]}, "realworld_noisy_finetune", label, REALWORLD_EVALS,
                    f"the eval video demonstrations re-rendered in the shifted domain, {label.lower()}; S-OnIS "
                    "without and with the prompt fine-tuned on one annotated demonstration in that domain")


# tbl: long_horizon: the 10-object scene (onis.envs.long_horizon) as its own chain -- a variant whose
# overrides (env.scene, ...) reach every stage, so its data, domain CLIP corpus and model, embeddings,
# S-OnIS, labels, Phi_dec, psi_enc / pi_tr and the two evaluations are its own; what it shares with the
# 4-object chain is the code, every hyperparameter it does not override and the evaluation protocol.
LONG_HORIZON_EVALS: tuple[str, ...] = ("evaluate_s_onis_language", "evaluate_s_onis_video", "evaluate_ceiling_s_onis")
_LONG_HORIZON = {"env.scene": "long_horizon", "env.subtasks": list(SCENE_SUBTASKS["long_horizon"]),
                 "env.max_steps_per_subtask": 250,                # its slowest subtasks ~180 steps, + a transit across the scene
                 "evaluation.K": list(range(1, 11)), "evaluation.levels": ["stationary"],
                 # DART noise: its transitions are tighter than the 4-object scene's; the expert completes
                 # 6.6 of 10 subtasks of the chain's train episodes with data.expert_noise's 0.2, 8.9 with
                 # 0.1 (noise-free 9.4; quick configs, train orders only:
                 # results/experiments/dart_expert_noise_long_horizon.json)
                 "data.expert_noise": 0.1,
                 # the domain CLIP corpus's clips follow train-order prefixes of up to 9 subtasks (the
                 # 4-object scene: 3), so that its frames show late-episode scenes, most objects moved
                 "clip.domain.max_prefix": 9,
                 # ours: a train episode's instruction fixes the order of its skills, and the environment's
                 # per-subtask reward where each ends (S-OnIS's labels of the chain's train steps: 58% right
                 # from the video alone, 62.8% with the order and the video's boundaries, 78.1% with the
                 # reward's boundaries named by the video, 94.6% in the 4-object scene; pi_tr's validation
                 # score after 3k updates 0.14 on the video's boundaries, 0.48 on the true subtasks, which
                 # the order and the reward give; docs/experiments.md)
                 "skills.s_onis.label_in_order": True, "skills.s_onis.label_boundaries": "reward"}
# the chain's sizes per profile (10-stage episodes are ~3x a 4-stage one's steps): quick trains on every one
# of the 13 dynamics configs (evaluation draws m ~ U[-0.45, 0.45]), one episode per train order and config,
# 16 annotated episodes, 2 demonstrations per eval order and 24 episodes per K
_LONG_HORIZON_SIZES = {
    "tiny": {"data.config_ids": [0, 12], "data.task_ids": [100, 101, 102, 103], "data.annotated_episodes": 4,
             "evaluation.K": [1, 2, 10], "clip.domain.max_prefix": 3},
    # pi_tr: 8,000 updates (the 4-object scene's 2,500: the chain's true-label validation score was still rising
    # at 2,500, docs/experiments.md "What limits tbl: long_horizon"; the rollout selection keeps the best)
    "quick": {"data.episodes_per_task": 1, "data.annotated_episodes": 16, "skill_transfer.steps": 8000,
              "data.eval_demos_per_task": 2, "data.val_demos_per_task": 1, "clip.domain.clips_per_subtask": 24},
}


# --------------------------------------------------------------------------- the table
VARIANTS: tuple[Variant, ...] = (
    # training-seed replicates of Tables 1/2 (the main run is seed 0); each ~48 min on quick
    # with 2 cores (docs/benchmarks.md)
    seed_variant(1),
    seed_variant(2),
    # table:temporal_contrastive -- positive-pair sampling of the dynamics encoder's contrast
    _pairs("pairs_fixed1", "fixed", 1, "Fixed±1"),
    _pairs("pairs_fixed10", "fixed", 10, "Fixed±10"),
    _pairs("pairs_random10", "random", 10, "Random±10"),
    # tbl: ablation_contrastive -- the dynamics encoder's losses, and pi_tr without h
    # both modalities: its S-OnIS is also Tables 1/2's column PAPER_MODEL (the language one is the ablation's cell)
    ablation(PAPER_MODEL[0], {"dynamics_encoder.vq": True}, "ablation_contrastive", "w/ Contra, w/ VQ",
             ("evaluate_s_onis_video", *_LANGUAGE), "h vector-quantized (the paper's model)"),
    ablation("no_contra_with_vq", {"dynamics_encoder.contrastive": False, "dynamics_encoder.vq": True},
             "ablation_contrastive", "wo/ Contra, w/ VQ", _LANGUAGE, "quantization without the contrastive loss"),
    ablation("no_contra", {"dynamics_encoder.contrastive": False}, "ablation_contrastive", "wo/ Contra, wo/ VQ",
             _LANGUAGE, "no contrastive loss (equ:L_CON) on psi_enc, neither quantization"),
    ablation("no_recon", {"dynamics_encoder.recon": False}, "ablation_contrastive", "wo/ Recon", _LANGUAGE,
             "no inverse-dynamics reconstruction loss (equ:L_REC)"),
    ablation("no_h", {"skill_transfer.dynamics_embedding": False}, "ablation_contrastive", "OnIS wo/h",
             _LANGUAGE + ("embedding_maps",),
             "pi_tr without the dynamics embedding h (fig:tsne-feat-appendix's OnIS wo/h)"),
    # noisyvisual -- corrupted video demonstrations (Appendix "Use Case Experiment Details")
    _noisy("color_jitter", "Color jitter"),
    _noisy("gaussian_noise", "Gaussian noise"),
    _noisy("cutout", "Cutout"),
    # table:novellanguage -- instruction variations (App. "Instruction variation")
    _rephrased("verb_replacement", "Verb replacement"),
    _rephrased("modifier_extension", "Modifier extension"),
    _rephrased("verbose_instruction", "Verbose instruction"),
    # ... and read with pretrained word knowledge (the offline domain text tower lacks the new words)
    _rephrased("verb_replacement", "Verb replacement", "wordllama"),
    _rephrased("modifier_extension", "Modifier extension", "wordllama"),
    _rephrased("verbose_instruction", "Verbose instruction", "wordllama"),
    # fig:prompt_sample_efficiency -- annotated sample size (4, 8, 16; the main model: all, 24 on quick);
    # tiny's data has 4 annotated episodes, so only n = 4 runs there
    _annotations(4),
    _annotations(8, ("quick", "paper")),
    _annotations(16, ("quick", "paper")),
    # tbl: realworld_noisy_finetune -- the stand-in (shifted render domain x noise, w/o and w/ fine-tune)
    _shifted("clean", "Shifted"),
    _shifted("noisy", "Shifted, noisy"),
    _shifted("very_noisy", "Shifted, very noisy"),
    # tbl: long_horizon -- its own chain on the 10-object scene, K = 1..10
    Variant("long_horizon", _LONG_HORIZON, targets=LONG_HORIZON_EVALS, group="ablations", table="long_horizon",
            label="10 objects", profile_overrides=_LONG_HORIZON_SIZES,
            doc="the long-horizon scene (10 objects): data, domain CLIP, S-OnIS, Phi_dec, psi_enc / pi_tr of its own; "
                "S-OnIS from language and video at K = 1..10"),
)
