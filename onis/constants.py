"""The project's vocabulary, written once: every other module (and params.yaml's schema)
takes these names from here.  Pure data: importing it imports nothing else of ``onis``
(nor numpy, torch or MuJoCo), so the Snakefile, the config and the CLI may use it freely.

Layering (checked by ``tests/test_layers.py``; a module may import only from its own layer
or a lower one, and no import cycle is allowed)::

    0 constants, utils, tracking       vocabulary, I/O helpers, seeding, progress bars, MLflow
    1 spec, params, config, stage_io   params.yaml: value specs, typed sections (the schema), loading;
                                       the named inputs of a stage command
    2 nn, train                        shared torch blocks (MLP, VQ, contrastive loss); the training
                                       loop, EMA + rollout selection, checkpoints
    3 envs                             multi-stage Meta-world with hidden dynamics
    4 data                             datasets (HDF5), instructions, index
    5 clip                             CLIP backbones, prompts, text embedding, frame embedding
    6 skills                           S-OnIS, U-OnIS, skill labels, skill decoder
    7 dynamics                         dynamics encoder + skill transfer (Algorithm 1)
    8 evaluate                         harness, agents, one-shot evaluation (Algorithm 2)
    9 baselines                        BC-Z, DT, Multi-DT, SPiRL (evaluated by layer 8's harness)
   10 report                           tables.md and figures
   11 pipeline, variants               the stage graph and its variants (ablations, use cases, seeds)
   12 cli, __main__                    the ``onis`` command line (``onis/cli/``: one module per group)
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Mapping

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
# a forward pass's precision (onis.utils.device.precision): auto = bf16 where the device computes it natively
PRECISIONS: tuple[str, ...] = ("auto", "fp32", "bf16")
# the "modality" of the ceiling runs (evaluate_ceiling_<enc>): no demonstration, the true skill at every step
CEILING_MODALITY = "true_skills"

# corruptions of the eval video demonstrations (paper: noisyvisual; onis.clip.noise), "none" first
VIDEO_NOISE_KINDS: tuple[str, ...] = ("none", "color_jitter", "gaussian_noise", "cutout", "combined")
# the eval video demonstrations' render domain (tbl: realworld_noisy_finetune stand-in; onis.envs.visual_shift)
DOMAIN_SHIFTS: tuple[str, ...] = ("none", "shifted")
# pretrained word knowledge for a closed-vocabulary text tower (onis.clip.word_knowledge), "none" first
WORD_KNOWLEDGE_KINDS: tuple[str, ...] = ("none", "wordllama")

# the held-out instruction rephrasings (table:novellanguage; phrases in onis.data.instructions.REPHRASINGS)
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

# ------------------------------------------------------------------ scenes and their task universes
# the environment's scenes (onis.envs.multistage.SCENES; params env.scene, absent = standard) and the
# subtasks each offers, in order: the standard scene's 4 slots, the long-horizon scene's 10 objects
# (tbl: long_horizon; onis.envs.long_horizon checks its objects against this table)
SCENES: tuple[str, ...] = ("standard", "long_horizon")
SCENE_SUBTASKS: dict[str, tuple[str, ...]] = {
    "standard": DEFAULT_SUBTASKS,
    "long_horizon": ("slide puck", "close drawer", "push button", "press handle", "pull lever", "insert stick",
                     "turn dial", "open faucet", "press coffee button", "open window"),
}

# the long-horizon tasks: 24 orders of its 10 subtasks (digit i = SCENE_SUBTASKS["long_horizon"][i]),
# 16 train and 8 eval; task id = LONG_HORIZON_TASK_BASE + position, so that a task id names one order
# in either scene.  The eval orders: drawn once with numpy.random.default_rng(2023).permutation(10)
# (an order skipped where its first two subtasks begin an earlier one).  The train orders cover the
# scene (TaskSet's coverage rule): every subtask begins one, and every subtask follows every other in
# one; none begins with an eval order's first two subtasks, so every eval task with K >= 2 is an order
# no training episode begins with.  Chosen greedily (experiments/long_horizon_orders.py, which prints
# the coverage table of docs/experiments.md) and written down here.  A K-stage task is the first K
# subtasks of an order (K = 1..10).
LONG_HORIZON_TASK_BASE = 100
_LONG_HORIZON_TRAIN = ("0862453197", "1560489273", "2836759014", "3510726498", "4091768523", "5437061829",
                       "6938047125", "7963021584", "8194657032", "9513678420", "6054187392", "7216503489",
                       "7406132958", "5294180673", "5871394260", "7684510293")
_LONG_HORIZON_EVAL = ("5197046328", "3859041627", "4356082971", "5392706814", "8731920465", "2954713086",
                      "7524318096", "6349820571")


@dataclass(frozen=True)
class TaskSet:
    """A scene's task universe: its subtasks, every task (id -> the ordered subtasks) and the
    fixed train / eval split of the ids."""
    scene: str
    subtasks: tuple[str, ...]
    tasks: Mapping[int, tuple[str, ...]]
    train_ids: tuple[int, ...]
    eval_ids: tuple[int, ...]

    def __post_init__(self):
        gaps = coverage_gaps(self.subtasks, [self.tasks[i] for i in self.train_ids])
        if gaps:
            raise ValueError(f"scene {self.scene!r}: the train tasks do not cover the scene: {'; '.join(gaps)}")

    @property
    def max_K(self) -> int:
        return len(self.subtasks)

    def seen_tasks(self, n: int) -> list[int]:
        """``n`` train task ids taken round-robin over their FIRST subtask (groups in the order
        of the train ids, each group's ids in order): every subtask a train task starts with is
        started by one of the first ``len(groups)`` ids, so a validation or seen-task episode set
        asks for each of them from the initial scene (ours; the first ``n`` train ids of the
        standard scene all start with "slide puck" or "close drawer").  The validation split
        (:func:`onis.evaluate.selection.validation_specs`) and ``table:language_stationary``'s
        seen tasks."""
        groups: dict[str, list[int]] = {}
        for i in self.train_ids:
            groups.setdefault(self.tasks[i][0], []).append(i)
        spread = [i for row in itertools.zip_longest(*groups.values()) for i in row if i is not None]
        return spread[: max(0, int(n))]


def coverage_gaps(subtasks, orders) -> list[str]:
    """What the train ``orders`` leave uncovered of the scene's ``subtasks`` (empty: covered; the
    coverage rule, ours): a subtask that begins no order (never done from the initial scene) and, in
    scenes of more than one subtask, an ordered pair (a, b) where b never directly follows a (never
    done from the scene a leaves).  K-subtask prefixes of the orders start where the orders start, so
    they add no coverage."""
    firsts = {o[0] for o in orders if o}
    follows = {(o[i], o[i + 1]) for o in orders for i in range(len(o) - 1)}
    gaps = [f"no train task begins with {s!r}" for s in subtasks if s not in firsts]
    missing = [f"{a} -> {b}" for a in subtasks for b in subtasks if a != b and (a, b) not in follows]
    if missing:
        gaps.append(f"{len(missing)} subtask pairs never follow each other ({', '.join(missing[:4])}"
                    f"{', ...' if len(missing) > 4 else ''})")
    return gaps


def _long_horizon_tasks() -> TaskSet:
    names = SCENE_SUBTASKS["long_horizon"]
    orders = [tuple(names[int(c)] for c in o) for o in _LONG_HORIZON_TRAIN + _LONG_HORIZON_EVAL]
    ids = tuple(LONG_HORIZON_TASK_BASE + i for i in range(len(orders)))
    n = len(_LONG_HORIZON_TRAIN)
    return TaskSet("long_horizon", names, dict(zip(ids, orders)), ids[:n], ids[n:])


TASK_SETS: dict[str, TaskSet] = {
    "standard": TaskSet("standard", DEFAULT_SUBTASKS, dict(enumerate(TASKS)), TRAIN_TASK_IDS, EVAL_TASK_IDS),
    "long_horizon": _long_horizon_tasks(),
}
# every task of every scene by id (EpisodeSpec.subtasks, the reports)
TASK_ORDERS: dict[int, tuple[str, ...]] = {i: t for ts in TASK_SETS.values() for i, t in ts.tasks.items()}


def scene_of(cfg) -> str:
    """The scene of a config (``env.scene``; absent: ``standard``)."""
    return getattr(cfg.env, "scene", None) or "standard"


def task_set(cfg_or_scene) -> TaskSet:
    """The task universe of a scene name or of a config's ``env.scene``."""
    return TASK_SETS[cfg_or_scene if isinstance(cfg_or_scene, str) else scene_of(cfg_or_scene)]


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
