"""Dataset generation, HDF5 schema, index, statistics and language instructions.

Importing this package is cheap (no MuJoCo): ``onis.envs`` is imported only when a
generator runs.  See ``onis/data/SCHEMA.md`` for the file layout.
"""
from .instructions import (REPHRASINGS, UnknownInstructionError, episode_instruction,
                           parse_instruction, subtask_instruction)
from .schema import SCHEMA_VERSION, SchemaError, validate_file

__all__ = [
    "SCHEMA_VERSION", "SchemaError", "validate_file", "REPHRASINGS", "UnknownInstructionError",
    "episode_instruction", "parse_instruction", "subtask_instruction",
    "generate_config_dataset", "generate_annotated", "generate_eval_demos",
    "build_index", "DatasetIndex", "dataset_stats",
]


def __getattr__(name):  # lazy re-exports
    if name in ("generate_config_dataset", "generate_annotated", "generate_eval_demos"):
        from . import generate

        return getattr(generate, name)
    if name in ("build_index", "DatasetIndex"):
        from . import index

        return getattr(index, name)
    if name == "dataset_stats":
        from . import stats

        return stats.dataset_stats
    raise AttributeError(name)
