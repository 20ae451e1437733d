"""The project's vocabulary, written once: every other module (and params.yaml's schema)
takes these names from here.  Pure data: importing it imports nothing else of ``onis``
(nor numpy, torch or MuJoCo), so the Snakefile, the config and the CLI may use it freely.

Layering (checked by ``tests/test_layers.py``; a module may import only from its own layer
or a lower one, and no import cycle is allowed)::

    0 constants, utils, tracking       vocabulary, I/O helpers, seeding, MLflow
    1 spec, params, config             params.yaml: value specs, typed sections (the schema), loading
    2 nn                               shared torch blocks (MLP, VQ, contrastive loss)
    3 envs                             multi-stage Meta-world with hidden dynamics
    4 data                             datasets (HDF5), instructions, index
    5 clip                             CLIP backbones, prompts, text embedding, frame embedding
    6 skills                           S-OnIS, U-OnIS, skill labels, skill decoder
    7 dynamics                         dynamics encoder + skill transfer (Algorithm 1)
    8 evaluate                         harness, agents, one-shot evaluation (Algorithm 2)
    9 baselines                        BC-Z, DT, Multi-DT, SPiRL (evaluated by layer 8's harness)
   10 report                           tables.md and figures
   11 pipeline, variants, seeds        the stage graph, its variants, replicate driver
   12 cli, cli_*, __main__             the ``onis`` command line
"""
from __future__ import annotations

import itertools

# non-stationarity levels of the evaluation (paper Table 1/2 columns), in this order
LEVELS: tuple[str, ...] = ("stationary", "low", "medium", "high")

# skill sequence encoders (paper Sec. 3.1): semi-supervised / unsupervised, and their names in the tables
ENCODERS: tuple[str, ...] = ("s_onis", "u_onis")
METHOD_NAMES: dict[str, str] = {"s_onis": "S-OnIS", "u_onis": "U-OnIS"}
FINETUNED = " w/ fine-tune"   # the method name's suffix where S-OnIS's prompt was fine-tuned (onis.skills.finetune)


def method_name(encoder: str, finetuned: bool = False) -> str:
    """The results' and tables' name of an OnIS method: "S-OnIS", "U-OnIS", "S-OnIS w/ fine-tune"."""
    return METHOD_NAMES[encoder] + (FINETUNED if finetuned else "")

# demonstration modalities
MODALITIES: tuple[str, ...] = ("video", "language")
# torch devices of params.yaml `device` (onis.utils.device): auto = CUDA where torch sees a GPU, else the CPU
DEVICES: tuple[str, ...] = ("auto", "cpu", "cuda")
# the "modality" of the ceiling runs (evaluate_ceiling_<enc>): no demonstration, the true skill at every step
CEILING_MODALITY = "true_skills"

# corruptions of the eval video demonstrations (paper: noisyvisual; onis.clip.noise), "none" first
VIDEO_NOISE_KINDS: tuple[str, ...] = ("none", "color_jitter", "gaussian_noise", "cutout", "combined")
# the eval video demonstrations' render domain (tbl: realworld_noisy_finetune stand-in; onis.envs.visual_shift)
DOMAIN_SHIFTS: tuple[str, ...] = ("none", "shifted")
# pretrained word knowledge for a closed-vocabulary text tower (onis.clip.word_knowledge), "none" first
WORD_KNOWLEDGE_KINDS: tuple[str, ...] = ("none", "wordllama")

# the held-out instruction rephrasings (table:novellanguage; phrases in onis.data.instructions.VARIANTS)
INSTRUCTION_VARIANTS: tuple[str, ...] = ("verb_replacement", "modifier_extension", "verbose_instruction")

# rendering cameras of the environment
CAMERAS: tuple[str, ...] = ("scene", "top", "front")

# subtask -> the object it acts on, for every object the environment can build (the four
# standard objects first, then the alternative slot objects, then the long-horizon ones);
# onis.envs.objects checks that its object registry matches this table
SUBTASK_OBJECTS: dict[str, str] = {
    "slide puck": "puck",
    "close drawer": "drawer",
    "push button": "button",
    "open door": "door",
    "close box": "box",
    "press handle": "handle",
    "pull lever": "lever",
    "insert stick": "stick",
    "turn dial": "dial",
    "open faucet": "faucet",
    "press coffee button": "coffee",
    "open window": "window",
}
SUBTASKS: tuple[str, ...] = tuple(SUBTASK_OBJECTS)

# the four subtasks of the standard scene; the 24 tasks are their orders
DEFAULT_SUBTASKS: tuple[str, ...] = SUBTASKS[:4]
DEFAULT_OBJECTS: tuple[str, ...] = tuple(SUBTASK_OBJECTS[s] for s in DEFAULT_SUBTASKS)

# the 24 tasks: all orders of the 4 default subtasks; task id = index (lexicographic order
# of permutations of DEFAULT_SUBTASKS)
TASKS: list[tuple[str, ...]] = list(itertools.permutations(DEFAULT_SUBTASKS))

# fixed, recorded 16/8 split: drawn once with numpy.random.default_rng(2023).permutation(24)
# and written down here, so that it never changes with numpy versions
EVAL_TASK_IDS: tuple[int, ...] = (1, 6, 8, 13, 14, 17, 20, 22)
TRAIN_TASK_IDS: tuple[int, ...] = tuple(i for i in range(24) if i not in EVAL_TASK_IDS)

# positive-pair sampling of the dynamics contrast (paper table:temporal_contrastive)
PAIR_STRATEGIES: tuple[str, ...] = ("fixed", "random", "episode")

# evaluation episode sets: the Tables 1/2 episodes, and table:language_stationary's
SPEC_SETS: tuple[str, ...] = ("oneshot", "unseen_stationary", "robustness")


def subtask_of(obj: str) -> str:
    """The subtask name of object ``obj`` (inverse of :data:`SUBTASK_OBJECTS`)."""
    for s, o in SUBTASK_OBJECTS.items():
        if o == obj:
            return s
    raise KeyError(f"no subtask acts on object {obj!r} (objects: {list(SUBTASK_OBJECTS.values())})")
