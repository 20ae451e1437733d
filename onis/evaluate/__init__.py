"""One-shot evaluation: the harness (lockstep envs, batched policies, metrics)."""
from .harness import (BatchPolicy, EpisodeResult, EpisodeSpec, episode_specs, evaluate, mean_ci, run_cell,
                      summarise)
from .oracle import ExpertPolicy, ZeroPolicy

__all__ = ["BatchPolicy", "EpisodeResult", "EpisodeSpec", "episode_specs", "evaluate", "mean_ci", "run_cell",
           "summarise", "ExpertPolicy", "ZeroPolicy"]
