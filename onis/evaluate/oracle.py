"""Reference policies for the harness: the scripted expert (an oracle that knows the task
and w_t, optionally blind to w_t) and a policy that does nothing."""
from __future__ import annotations

import numpy as np

from onis.envs import Expert

from .harness import BatchPolicy


class ExpertPolicy(BatchPolicy):
    """The rule-based expert through the batch interface (upper bound of the tables)."""

    def __init__(self, compensate: bool = True):
        self.compensate = compensate

    def reset(self, envs, specs):
        self.experts = [Expert(env, compensate=self.compensate) for env in envs]

    def act(self, obs, infos, alive):
        out = np.zeros((len(obs), 4), dtype=np.float32)
        for k in np.flatnonzero(alive):
            out[k] = self.experts[k].act(obs[k], infos[k])
        return out


class ZeroPolicy(BatchPolicy):
    def reset(self, envs, specs):
        pass

    def act(self, obs, infos, alive):
        return np.zeros((len(obs), 4), dtype=np.float32)
