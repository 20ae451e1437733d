"""Multi-stage Meta-world with hidden time-varying dynamics (paper Sec. 4, Appendix A).

See ``CONTRACT.md`` beside this file for the public API that the rest of the package uses.
"""
from __future__ import annotations

from .gl import select_gl_backend

select_gl_backend()

import gymnasium as gym  # noqa: E402

from onis.constants import DEFAULT_SUBTASKS, EVAL_TASK_IDS, TASKS, TRAIN_TASK_IDS  # noqa: E402

from .dynamics import (DynamicsParams, EVAL_M_RANGE, LEVEL_B_RANGES, LEVELS, TRAIN_M_VALUES,  # noqa: E402
                       sample_eval_dynamics, training_configs)
from .experts import Expert  # noqa: E402
from .multistage import (ACTION_DIM, CAMERAS, DEFAULT_OBJECTS, STATE_DIM, SUBTASKS,  # noqa: E402
                         MultiStageMetaWorld, state_layout)

ENV_ID = "onis/MultiStageMetaWorld-v0"
if ENV_ID not in gym.registry:
    gym.register(id=ENV_ID, entry_point="onis.envs.multistage:MultiStageMetaWorld")

__all__ = ["SUBTASKS", "DEFAULT_SUBTASKS", "DEFAULT_OBJECTS", "TASKS", "TRAIN_TASK_IDS", "EVAL_TASK_IDS",
           "DynamicsParams", "TRAIN_M_VALUES", "training_configs", "LEVELS", "LEVEL_B_RANGES",
           "EVAL_M_RANGE", "sample_eval_dynamics", "MultiStageMetaWorld", "Expert", "STATE_DIM",
           "ACTION_DIM", "CAMERAS", "state_layout", "ENV_ID"]
