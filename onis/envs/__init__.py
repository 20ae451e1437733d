"""Multi-stage Meta-world with hidden time-varying dynamics (paper Sec. 4, Appendix A).

See ``CONTRACT.md`` beside this file for the public API that the rest of the package uses.
"""
from __future__ import annotations

from .gl import select_gl_backend

select_gl_backend()

import itertools  # noqa: E402

import gymnasium as gym  # noqa: E402

from onis.constants import DEFAULT_SUBTASKS  # noqa: E402

from .dynamics import (DynamicsParams, EVAL_M_RANGE, LEVEL_B_RANGES, LEVELS, TRAIN_M_VALUES,  # noqa: E402
                       sample_eval_dynamics, training_configs)
from .experts import Expert  # noqa: E402
from .multistage import (ACTION_DIM, CAMERAS, DEFAULT_OBJECTS, STATE_DIM, SUBTASKS,  # noqa: E402
                         MultiStageMetaWorld, state_layout)

# the 24 tasks: all orders of the 4 default subtasks; task id = index (lexicographic order
# of permutations of DEFAULT_SUBTASKS)
TASKS: list[tuple[str, ...]] = list(itertools.permutations(DEFAULT_SUBTASKS))

# fixed, recorded 16/8 split: drawn once with numpy.random.default_rng(2023).permutation(24)
# and written down here, so that it never changes with numpy versions
EVAL_TASK_IDS: tuple[int, ...] = (1, 6, 8, 13, 14, 17, 20, 22)
TRAIN_TASK_IDS: tuple[int, ...] = tuple(i for i in range(24) if i not in EVAL_TASK_IDS)

ENV_ID = "onis/MultiStageMetaWorld-v0"
if ENV_ID not in gym.registry:
    gym.register(id=ENV_ID, entry_point="onis.envs.multistage:MultiStageMetaWorld")

__all__ = ["SUBTASKS", "DEFAULT_SUBTASKS", "DEFAULT_OBJECTS", "TASKS", "TRAIN_TASK_IDS", "EVAL_TASK_IDS",
           "DynamicsParams", "TRAIN_M_VALUES", "training_configs", "LEVELS", "LEVEL_B_RANGES",
           "EVAL_M_RANGE", "sample_eval_dynamics", "MultiStageMetaWorld", "Expert", "STATE_DIM",
           "ACTION_DIM", "CAMERAS", "state_layout", "ENV_ID"]
