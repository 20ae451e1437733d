"""The params schema as typed sections: one frozen dataclass per ``params.yaml`` section,
its fields named exactly as the section's keys, each with its spec (type, range, choices);
a section's cross-field checks are its ``validate()``.  :data:`SCHEMA` (the validator
:mod:`onis.config` runs on the merged profile) is derived from these classes, and
``cfg.<section>`` of a loaded :class:`onis.config.Config` is an instance of them, so code
reads ``cfg.dynamics_encoder.codebook_dim`` -- the key's own name, typed -- and nothing
renames a key on the way (``tests/test_config.py`` checks the names against params.yaml).

The values are the paper's (Appendix A/B) in params.yaml; its comments say which are ours.
"""
from __future__ import annotations

import dataclasses

from onis.constants import (CAMERAS, DEVICES, DOMAIN_SHIFTS, INSTRUCTION_VARIANTS, LEVELS, PAIR_STRATEGIES, PRECISIONS, SCENE_SUBTASKS,
                            SCENES, SUBTASKS, TASK_SETS, VIDEO_NOISE_KINDS, WORD_KNOWLEDGE_KINDS, scene_of)
from onis.spec import Bool, Float, Int, List, Opt, Params, Str, fail, interval, ordered_interval, param, section

RENDER_SIZES = (64, 96, 112, 128, 224)
ACTIVATIONS = ("leaky_relu", "relu", "gelu", "tanh")
SUBTASK_NAMES = tuple(sorted(SUBTASKS))
SEQUENCES = ("segment", "sticky", "argmax")
LABEL_BOUNDARIES = ("video", "reward")   # skills.s_onis.label_boundaries
BACKBONES = ("auto", "openai", "domain", "random")
RECURRENT = ("lstm", "gru")
LANGUAGE_CONTEXTS = ("sentence", "clauses")
U_ONIS_CODES = ("online", "held")
HOLDS = ("step", "horizon", "reward")
CONDITIONINGS = ("concat", "film")   # how BC-Z's policy reads the task embedding
VIDEO_PAIRINGS = ("episode", "task")  # which train video conditions a baseline's training sample

_lr = Float(0.0, 1.0, min_exclusive=True)
_batch = Int(1, 1 << 16)
_layers = Int(1, 64)
_hidden = Int(1, 1 << 14)
_act = Str(ACTIVATIONS)
_seed = Int(0, 2**31 - 1)
_steps = Int(1, 10_000_000)
_alpha = Float(0.0, 100.0, min_exclusive=True)


def _multiple_of_heads(sec, width: str) -> None:
    w, h = getattr(sec, width), sec.n_heads
    if w % h:
        fail(width, w, f"must be a multiple of n_heads = {h}")


# --------------------------------------------------------------------------- env / dynamics / data
@section
class Env(Params):
    subtasks: list = param(List(Str(SUBTASK_NAMES), min_len=1, max_len=10, unique=True))
    max_steps_per_subtask: int = param(Int(10, 10_000))
    w_scale: float = param(Float(0.0, 1.0))
    jitter: float = param(Float(0.0, 0.2))
    camera: str = param(Str(CAMERAS))
    # the scene (onis.constants.SCENES); absent: standard.  long_horizon (tbl: long_horizon) takes its
    # 10 subtasks in subtasks, in onis.constants.SCENE_SUBTASKS' order
    scene: str | None = param(Opt(Str(SCENES)))

    def validate(self):
        if self.scene not in (None, "standard") and tuple(self.subtasks) != SCENE_SUBTASKS[self.scene]:
            fail("subtasks", self.subtasks, f"scene {self.scene} has the subtasks {list(SCENE_SUBTASKS[self.scene])}")


class _Levels(Params):
    def validate(self):
        for lv, iv in self.items():
            ordered_interval(iv, lv)


# b ~ U[lo, hi] per non-stationarity level: one field per name of onis.constants.LEVELS
Levels = dataclasses.make_dataclass("Levels", [(lv, list, param(interval(0.0, 10.0))) for lv in LEVELS],
                                    bases=(_Levels,), frozen=True, kw_only=True,
                                    namespace={"__module__": __name__})


@section
class Dynamics(Params):
    train_m: list = param(List(Float(-1.0, 1.0), min_len=1, max_len=64, unique=True))
    levels: Levels
    eval_m: list = param(interval(-1.0, 1.0))

    def validate(self):
        ordered_interval(self.eval_m, "eval_m")


@section
class Data(Params):
    episodes_per_task: int = param(Int(1, 1000))
    annotated_episodes: int = param(Int(1, 10_000))
    eval_demos_per_task: int = param(Int(1, 1000))
    val_demos_per_task: int = param(Int(1, 1000))
    render_size: int = param(Int(choices=RENDER_SIZES))
    frame_stride: int = param(Int(1, 100))
    seed: int = param(_seed)
    config_ids: list = param(List(Int(0, 63), min_len=1, unique=True))
    expert_noise: float = param(Float(0.0, 1.0))   # DART: std of the noise on the executed arm action (train data)
    expert_noise_rho: float = param(Float(0.0, 0.99))  # AR(1) coefficient of that noise per step (0: white)
    # optional: restrict the train tasks (ids of the scene's train tasks, onis.constants.task_set)
    task_ids: list | None = param(Opt(List(Int(0, 10_000), min_len=1, unique=True)))


# --------------------------------------------------------------------------- clip
@section
class DomainClip(Params):
    clips_per_subtask: int = param(Int(1, 100_000))
    heldout_fraction: float = param(Float(0.0, 0.9))
    max_prefix: int = param(Int(0, 9))
    frame_stride: int = param(Int(1, 100))
    seed: int = param(_seed)
    vision_arch: str = param(Str(("vit", "resnet")))
    image_size: int = param(Int(choices=(32, 48, 64, 96, 112, 128, 160, 224)))
    patch_size: int = param(Int(2, 64))
    vision_width: int = param(Int(8, 2048))
    vision_layers: int = param(_layers)
    text_width: int = param(Int(64, 2048))
    text_layers: int = param(_layers)
    embed_dim: int = param(Int(16, 2048))
    epochs: int = param(Int(1, 10_000))
    batch_size: int = param(_batch)
    lr: float = param(_lr)
    weight_decay: float = param(Float(0.0, 1.0))
    warmup_steps: int = param(Int(0, 1_000_000))

    def validate(self):
        resnet = self.vision_arch == "resnet"
        for w in ("text_width",) + (() if resnet else ("vision_width",)):
            if getattr(self, w) % 64:
                fail(w, getattr(self, w), "must be a multiple of 64 (64-dim attention heads)")
        if resnet and (self.vision_width % 2 or self.image_size % 32):
            fail("image_size", self.image_size, "resnet: must be a multiple of 32 (and vision_width even)")
        if not resnet and self.image_size % self.patch_size:
            fail("patch_size", self.patch_size, f"must divide image_size = {self.image_size}")


@section
class Clip(Params):
    backbone: str = param(Str(BACKBONES))
    openai_model: str = param(Str())            # open_clip config of the openai backbone
    openai_hf_hub: str = param(Str())           # Hugging Face repo of its weights
    openai_path: str | None = param(Opt(Str()))  # local checkpoint file or folder (optional)
    precision: str = param(Str(PRECISIONS))
    embed_batch: int = param(_batch)
    domain: DomainClip


# --------------------------------------------------------------------------- skills
@section
class SOnIS(Params):
    batch_size: int = param(_batch)
    prompt_tokens: int = param(Int(1, 77))
    prompt_dim: int = param(Int(1, 4096))
    clip_frames: int = param(Int(1, 1000))
    contrastive_alpha: float = param(_alpha)
    lr: float = param(_lr)
    steps: int = param(_steps)
    label_at: str = param(Str(("start", "middle")))
    # ours, optional (absent: false, the paper): the train labels decode only where each skill begins,
    # their order being the episode's instruction's (the long-horizon chain sets it)
    label_in_order: bool | None = param(Opt(Bool()))
    # ours, optional (absent: video, the paper): where the train labels' skills begin -- decoded from the
    # video (video) or where the environment's per-subtask reward fired (reward; the long-horizon chain)
    label_boundaries: str | None = param(Opt(Str(LABEL_BOUNDARIES)))
    sequence: str = param(Str(SEQUENCES))
    switch_penalty: float = param(Float(0.0, 1000.0))
    annotations: int | None = param(Opt(Int(1, 10_000)))   # the first n annotated episodes (None: all)


@section
class UOnIS(Params):
    batch_size: int = param(_batch)
    encoder: str = param(Str(("causal_transformer",)))
    n_layers: int = param(_layers)
    n_heads: int = param(Int(1, 64))
    codebook_size: int = param(Int(1, 4096))
    codebook_dim: int = param(Int(1, 4096))
    lr: float = param(_lr)
    subtraj_len: int = param(Int(1, 1000))
    contrastive_alpha: float = param(_alpha)
    d_model: int = param(Int(4, 4096))
    video_tokens: int = param(Int(1, 256))
    bc_layers: int = param(_layers)
    bc_hidden: int = param(_hidden)
    vq_beta: float = param(Float(0.0, 10.0))
    negatives: int = param(Int(0, 100_000))
    steps: int = param(_steps)
    # ours, optional (absent: the paper): Phi_L(l) as one embedding of the whole instruction (sentence) or
    # as its clauses' embeddings in order (clauses); train also on the k-subtask prefixes of the episodes,
    # cut where the per-subtask reward says subtask k was done (prefixes)
    language_context: str | None = param(Opt(Str(LANGUAGE_CONTEXTS)))
    prefixes: bool | None = param(Opt(Bool()))
    # ours, optional (absent: step, the paper): how long a code holds, in training, labelling and deployment --
    # one step | horizon (H = subtraj_len steps, LISA's options) | reward (until the next per-subtask reward)
    hold: str | None = param(Opt(Str(HOLDS)))

    def validate(self):
        _multiple_of_heads(self, "d_model")


@section
class MLP(Params):
    """An MLP module's section (the skill decoder, psi_dec)."""

    n_layers: int = param(_layers)
    hidden: int = param(_hidden)
    activation: str = param(_act)
    lr: float = param(_lr)


@section
class SkillDecoder(MLP):
    done_window: int = param(Int(0, 100))
    batch_size: int = param(_batch)
    steps: int = param(_steps)


@section
class Selection(Params):
    """The S-OnIS video decoding candidates scored on the VALIDATION demos (eval_skills)."""

    sequence: list = param(List(Str(SEQUENCES), min_len=1, unique=True))
    switch_penalty: list = param(List(Float(0.0, 1000.0), min_len=1, unique=True))


@section
class Skills(Params):
    seed: int = param(_seed)
    s_onis: SOnIS
    u_onis: UOnIS
    decoder: SkillDecoder
    selection: Selection


# --------------------------------------------------------------------------- dynamics encoder / transfer
@section
class DynamicsEncoder(Params):
    batch_size: int = param(_batch)
    n_fc_layers: int = param(Int(2, 64))      # n - 1 per step before the recurrent layer, 1 after it
    recurrent: str = param(Str(RECURRENT))
    activation: str = param(_act)
    codebook_size: int = param(Int(1, 4096))
    codebook_dim: int = param(Int(1, 4096))
    lr: float = param(_lr)
    subtraj_len: int = param(Int(1, 1000))
    hidden: int = param(_hidden)
    input_dims: int = param(Int(1, 1000))
    contrastive: bool = param(Bool())
    vq: bool = param(Bool())
    recon: bool = param(Bool())
    pair_strategy: str = param(Str(PAIR_STRATEGIES))
    pair_n: int = param(Int(1, 100_000))
    contrastive_alpha: float = param(_alpha)
    decoder: MLP


@section
class RolloutSelection(Params):
    """Model selection of Algorithm 1 by rollouts on the validation split (onis.evaluate.selection)."""

    every: int = param(Int(0, 10_000_000))     # steps between validations (0: off, deploy the final weights)
    episodes: int = param(Int(1, 10_000))      # validation episodes per K
    K: list = param(List(Int(1, 10), min_len=1, unique=True))


@section
class BaselineSelection(RolloutSelection):
    """The baselines' rollout selection, with the convergence rule (ours): stop once two
    consecutive validation scores differ by less than ``converge_delta`` (0: off, run all the
    steps), not before ``min_steps`` updates."""

    converge_delta: float = param(Float(0.0, 1.0))
    min_steps: int = param(Int(0, 10_000_000))


@section
class SkillTransfer(Params):
    batch_size: int = param(_batch)
    n_layers: int = param(_layers)
    hidden: int = param(_hidden)
    activation: str = param(_act)
    lr: float = param(_lr)
    steps: int = param(_steps)
    seed: int = param(_seed)
    ema: float = param(Float(0.0, 0.99999))   # decay of the weights' EMA (0: off); the EMA is the model
    selection: RolloutSelection
    dynamics_embedding: bool = param(Bool())  # pi_tr reads h (false: the ablation "OnIS wo/h")


# --------------------------------------------------------------------------- baselines
@section
class BCZ(Params):
    batch_size: int = param(_batch)
    n_layers: int = param(_layers)
    hidden: int = param(_hidden)
    subtraj_len: int = param(Int(1, 1000))
    lr: float = param(_lr)
    policy_layers: int = param(_layers)
    policy_hidden: int = param(_hidden)
    action_history_dropout: float = param(Float(0.0, 1.0))
    conditioning: str = param(Str(CONDITIONINGS))
    steps: int = param(_steps)


@section
class DT(Params):
    batch_size: int = param(_batch)
    n_layers: int = param(_layers)
    embed_dim: int = param(Int(1, 4096))
    n_heads: int = param(Int(1, 64))
    dropout: float = param(Float(0.0, 0.99))
    lr: float = param(_lr)
    context_len: int = param(Int(1, 1000))
    return_bins: int = param(Int(2, 1000))
    expert_kappa: float = param(Float(0.0, 1000.0))
    steps: int = param(_steps)
    # ours, optional (absent: 0, plain Adam at a constant lr): the reference DT's optimiser
    weight_decay: float | None = param(Opt(Float(0.0, 1.0)))     # > 0: AdamW
    warmup_steps: int | None = param(Opt(Int(0, 10_000_000)))    # linear lr warm-up
    grad_clip: float | None = param(Opt(Float(0.0, 1000.0)))     # > 0: clip the gradient norm
    precision: str | None = param(Opt(Str(PRECISIONS)))    # the training forward pass (absent: fp32)

    def validate(self):
        _multiple_of_heads(self, "embed_dim")


@section
class SPiRL(Params):
    batch_size: int = param(_batch)
    encoder_fc_layers: int = param(_layers)
    encoder: str = param(Str(RECURRENT))
    n_layers: int = param(_layers)
    hidden: int = param(_hidden)
    subtraj_len: int = param(Int(1, 1000))
    skill_dim: int = param(Int(1, 4096))
    lr: float = param(_lr)
    prior_layers: int = param(_layers)
    prior_hidden: int = param(_hidden)
    beta: float = param(Float(0.0, 100.0))
    steps: int = param(_steps)


@section
class Baselines(Params):
    seed: int = param(_seed)
    ema: float = param(Float(0.0, 0.99999))   # as skill_transfer.ema: the EMA of the weights is the model
    selection: BaselineSelection              # as skill_transfer.selection, with the baseline's own policy
    # ours, optional (absent: false, the episodes only): train also on the k-subtask prefixes of the
    # episodes (the augmentation skills.u_onis.prefixes gives U-OnIS; onis.baselines.common.load_train_set)
    prefixes: bool | None = param(Opt(Bool()))
    # ours, optional (absent: 1, the mean of the frames): a video context of this many ordered chunk means
    video_tokens: int | None = param(Opt(Int(1, 64)))
    # ours, optional (absent: episode, the sample's own episode): the video a training sample is
    # conditioned on; task: a random train episode of the same task and prefix (a demonstration)
    video_pairing: str | None = param(Opt(Str(VIDEO_PAIRINGS)))
    # ours, optional (absent: false): DT and SPiRL, which concatenate the CLIP conditioning to the state,
    # standardise it per dimension by the train contexts, as the state is
    context_norm: bool | None = param(Opt(Bool()))
    bcz: BCZ
    dt: DT
    spirl: SPiRL


# --------------------------------------------------------------------------- evaluation
@section
class Evaluation(Params):
    episodes_per_cell: int = param(Int(1, 100_000))
    K: list = param(List(Int(1, 10), min_len=1, unique=True))
    levels: list = param(List(Str(LEVELS), min_len=1, unique=True))
    seed: int = param(_seed)
    tasks: int = param(Int(1, 8))
    batch: int = param(Int(1, 4096))
    decoder_threshold: float = param(Float(0.0, 1.0, min_exclusive=True))
    decoder_hold: int = param(Int(1, 1_000))
    min_skill_steps: int = param(Int(0, 10_000))
    unseen_m: list = param(interval(-5.0, 5.0))
    instruction_variant: str = param(Str(("none",) + INSTRUCTION_VARIANTS))
    # ours, optional: U-OnIS's code at deployment, re-inferred at every step (online, absent: Algorithm 2 as
    # written) or held while Phi_dec says its skill goes on, with the S-OnIS switching rule above (held)
    u_onis_codes: str | None = param(Opt(Str(U_ONIS_CODES)))


@section
class Robustness(Params):
    """fig:dynamics_robustness: stationary episodes with m ~ U(m), binned by |m| (edges)."""
    m: list = param(interval(-5.0, 5.0))
    bins: list = param(List(Float(0.0, 5.0), min_len=2, ascending=True))


@section
class VideoNoise(Params):
    """noisyvisual: corruptions of the eval video demonstrations' frames (onis.clip.noise)."""
    kind: str = param(Str(VIDEO_NOISE_KINDS))
    seed: int = param(_seed)
    brightness: float = param(Float(0.0, 1.0))
    contrast: float = param(Float(0.0, 1.0))
    saturation: float = param(Float(0.0, 1.0))
    hue: float = param(Float(0.0, 0.5))
    gaussian_mean: float = param(Float(-255.0, 255.0))
    gaussian_variance: list = param(interval(0.0, 65025.0))   # on 0-255 pixels, [low, high]
    cutout_squares: int = param(Int(0, 10_000))
    cutout_size: int = param(Int(1, 4096))
    cutout_at: int = param(Int(1, 4096))

    def validate(self):
        ordered_interval(self.gaussian_variance, "gaussian_variance")


@section
class DomainShift(Params):
    """The real-world stand-in (tbl: realworld_noisy_finetune): the eval video demonstrations
    re-rendered in a shifted visual domain (onis.envs.visual_shift), and the one-demonstration
    prompt fine-tune (onis.skills.finetune)."""
    kind: str = param(Str(DOMAIN_SHIFTS))
    camera_offset: list = param(List(Float(-0.5, 0.5), min_len=3, max_len=3))   # metres, added to the camera's position
    camera_tilt: float = param(Float(-30.0, 30.0))       # degrees, the camera turned about its own horizontal axis
    light_scale: float = param(Float(0.0, 4.0))          # every light's diffuse / ambient / specular x this
    hue_shift: float = param(Float(-0.5, 0.5))           # every colour's hue rotated by this fraction of the circle
    saturation_scale: float = param(Float(0.0, 4.0))     # ... and its saturation x this
    finetune_episodes: int = param(Int(1, 10_000))       # the first n annotated episodes, rendered in the shifted domain
    finetune_steps: int = param(_steps)
    finetune_lr: float = param(_lr)


@section
class WordKnowledge(Params):
    """Pretrained word knowledge for the instructions of the language evaluations when the text
    tower's vocabulary is closed (the offline ``domain`` backbone; onis.clip.word_knowledge)."""
    kind: str = param(Str(WORD_KNOWLEDGE_KINDS))
    threshold: float = param(Float(0.0, 1.0))   # cosine similarity a replacement word needs (else the word is dropped)


# --------------------------------------------------------------------------- the whole file
@section
class OnisParams(Params):
    """params.yaml after the profile merge (``profiles`` is handled by onis.config)."""

    profile: str = param(Str())
    # an execution setting (onis.utils.device), in no stage's params hash; absent: auto
    device: str | None = param(Opt(Str(DEVICES)))
    env: Env
    dynamics: Dynamics
    data: Data
    clip: Clip
    skills: Skills
    dynamics_encoder: DynamicsEncoder
    skill_transfer: SkillTransfer
    baselines: Baselines
    evaluation: Evaluation
    robustness: Robustness
    video_noise: VideoNoise
    domain_shift: DomainShift
    word_knowledge: WordKnowledge

    def validate(self):
        n = len(self.dynamics.train_m)
        for i, c in enumerate(self.data.config_ids):
            if c >= n:
                fail(f"data.config_ids[{i}]", c, f"must be in [0, {n - 1}] (index into dynamics.train_m)")
        scene = scene_of(self)
        train = TASK_SETS[scene].train_ids
        for i, t in enumerate(self.data.task_ids or ()):
            if t not in train:
                fail(f"data.task_ids[{i}]", t, f"must be a train task of the scene {scene}: one of {list(train)}")
        if self.skills.u_onis.hold == "reward" and (self.evaluation.u_onis_codes or "online") != "held":
            # deployment sees no reward: Phi_dec must end the held codes (onis.evaluate.onis_policy.UOnISPolicy)
            fail("evaluation.u_onis_codes", self.evaluation.u_onis_codes,
                 "must be held where skills.u_onis.hold is reward (no reward is seen at deployment)")


SCHEMA = OnisParams.schema()

__all__ = ["SCHEMA", "OnisParams", "Env", "Dynamics", "Levels", "Data", "Clip", "DomainClip", "Skills", "SOnIS",
           "UOnIS", "MLP", "SkillDecoder", "Selection", "DynamicsEncoder", "SkillTransfer", "Baselines", "BCZ", "DT", "DomainShift",
           "WordKnowledge", "SPiRL", "Evaluation", "RENDER_SIZES", "ACTIVATIONS"]
