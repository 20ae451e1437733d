"""One-shot evaluation harness: eval tasks x K x non-stationarity levels x episodes.

Every policy (OnIS, the baselines, the scripted expert as an oracle) acts through one
interface, :class:`BatchPolicy`: at the start of a batch of episodes it gets one
demonstration context per environment, then it is asked for the actions of all live
environments at once (batched inference), so that evaluation costs close to the
simulator alone.  Environments of one cell (task, K, level) step in lockstep.

Episode seeds and dynamics are a pure function of (seed, task, K, level, episode), so
every policy meets exactly the same episodes.  The score of an episode is the paper's
success rate: subtasks completed in order / K (the env counts only in-order subtasks).
"""
from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, Callable, Sequence

import numpy as np

from onis.constants import LEVELS, TASK_ORDERS
from onis.utils.progress import progress as progress_bar
from onis.utils.stats import method_of
from onis.envs import EVAL_TASK_IDS, DynamicsParams, MultiStageMetaWorld, sample_eval_dynamics

__all__ = ["EpisodeSpec", "EpisodeResult", "BatchPolicy", "EnvPool", "episode_specs", "run_cell", "evaluate",
           "summarise", "mean_ci"]


@dataclass(frozen=True)
class EpisodeSpec:
    task_id: int
    K: int
    level: str
    episode: int
    seed: int
    m: float
    b: float

    @property
    def subtasks(self) -> tuple[str, ...]:
        return TASK_ORDERS[self.task_id][: self.K]


@dataclass(frozen=True)
class EpisodeResult(EpisodeSpec):
    """An evaluated episode: its spec plus the outcome."""

    completed: int = 0
    score: float = 0.0    # completed / K
    success: bool = False  # all K done
    steps: int = 0


class BatchPolicy:
    """Interface of every evaluated policy.

    ``reset(envs, specs)`` starts a batch of episodes (one demonstration per env is the
    policy's business: it reads what it needs from the spec, e.g. the eval task's video
    demonstration or instruction); ``act(obs, infos, alive)`` returns actions (n, 4) for
    all envs (rows of finished envs are ignored).
    """

    def reset(self, envs: Sequence[MultiStageMetaWorld], specs: Sequence[EpisodeSpec]) -> None:
        raise NotImplementedError

    def act(self, obs: np.ndarray, infos: Sequence[dict], alive: np.ndarray) -> np.ndarray:
        raise NotImplementedError


def _cell_seed(seed: int, task_id: int, K: int, level: str) -> np.random.SeedSequence:
    return np.random.SeedSequence([seed, task_id, K, LEVELS.index(level)])


def episode_specs(task_ids: Sequence[int] = EVAL_TASK_IDS, Ks: Sequence[int] = (1, 2, 4),
                  levels: Sequence[str] = LEVELS, episodes: int = 10,
                  seed: int = 0, m_range=(-0.45, 0.45), level_b: dict | None = None) -> list[EpisodeSpec]:
    """The evaluation episodes, deterministic in their arguments."""
    out = []
    for tid in task_ids:
        for K in Ks:
            for level in levels:
                ss = _cell_seed(seed, tid, K, level)
                rng = np.random.default_rng(ss)
                for e in range(episodes):
                    d = sample_eval_dynamics(level, rng, m_range=tuple(m_range), levels=level_b)
                    out.append(EpisodeSpec(tid, K, level, e, int(rng.integers(2**31 - 1)), d.m, d.b))
    return out


def run_cell(policy: BatchPolicy, specs: Sequence[EpisodeSpec], env_kwargs: dict | None = None,
             envs: list | None = None) -> list[EpisodeResult]:
    """Run a batch of episodes (same K; tasks may differ) in lockstep with batched policy calls.
    ``envs``: one environment per spec, built for its task (default: built here)."""
    env_kwargs = dict(env_kwargs or {})
    if not specs:
        return []
    if len({s.K for s in specs}) != 1:
        raise ValueError("run_cell: all episodes of a batch must share K")
    if envs is None:
        envs = [MultiStageMetaWorld(subtasks=sp.subtasks, **env_kwargs) for sp in specs]
    if any(tuple(env.subtasks) != sp.subtasks for env, sp in zip(envs, specs)):
        raise ValueError("run_cell: an environment was built for another task than its episode's")
    obs, infos = [], []
    for env, sp in zip(envs, specs):
        o, i = env.reset(seed=sp.seed, options={"dynamics": DynamicsParams(m=sp.m, b=sp.b)})
        obs.append(o)
        infos.append(i)
    obs = np.stack(obs)
    alive = np.ones(len(envs), dtype=bool)
    policy.reset(envs, specs)
    while alive.any():
        actions = np.asarray(policy.act(obs, infos, alive), dtype=np.float32)
        for k in np.flatnonzero(alive):
            o, _, term, trunc, info = envs[k].step(actions[k])
            obs[k], infos[k] = o, info
            if term or trunc:
                alive[k] = False
    return [EpisodeResult(**asdict(sp), completed=int(i["n_completed"]), score=i["n_completed"] / sp.K,
                          success=bool(i["success"]), steps=int(env.t))
            for sp, i, env in zip(specs, infos, envs)]


class EnvPool:
    """Environments built once and reused across batches (and, given to :func:`evaluate` again,
    across evaluations: a model selection's validations), each retargeted to its episode's task
    (:meth:`MultiStageMetaWorld.set_subtasks`): every task of a scene shares its model, so the pool
    never holds more environments than the largest batch (each a MuJoCo model and data, ~25 MB;
    one environment kept per task prefix held ~13 GB after the 576 episodes of a quick evaluation)."""

    def __init__(self, env_kwargs: dict | None):
        self.kw = dict(env_kwargs or {})
        self.free: list = []

    def __len__(self) -> int:
        return len(self.free)

    def take(self, specs: Sequence[EpisodeSpec]) -> list:
        out = []
        for sp in specs:
            if not self.free:
                out.append(MultiStageMetaWorld(subtasks=sp.subtasks, **self.kw))
                continue
            env = self.free.pop()
            if tuple(env.subtasks) != sp.subtasks:
                env.set_subtasks(sp.subtasks)
            out.append(env)
        return out

    def give(self, envs) -> None:
        self.free.extend(envs)


def evaluate(policy: BatchPolicy, specs: Sequence[EpisodeSpec], env_kwargs: dict | None = None,
             batch: int = 16, progress: bool = True, on_result: Callable | None = None,
             pool: EnvPool | None = None) -> list[EpisodeResult]:
    """All episodes, grouped by K into lockstep batches of at most ``batch`` envs (results in
    the order of ``specs``).  ``pool``: environments to reuse (built with the same ``env_kwargs``;
    default: a new pool)."""
    groups: dict[int, list[int]] = {}
    for i, s in enumerate(specs):
        groups.setdefault(s.K, []).append(i)
    results: list = [None] * len(specs)
    pool = EnvPool(env_kwargs) if pool is None else pool
    bar = progress_bar(total=len(specs), desc="evaluate", enabled=progress)
    for K, idx in groups.items():
        for i in range(0, len(idx), batch):
            chunk = idx[i:i + batch]
            envs = pool.take([specs[j] for j in chunk])
            res = run_cell(policy, [specs[j] for j in chunk], env_kwargs, envs)
            pool.give(envs)
            for j, r in zip(chunk, res):
                results[j] = r
                if on_result:
                    on_result(r)
            bar.update(len(chunk))
    bar.close()
    return results


def mean_ci(scores: Sequence[float]) -> tuple[float, float, float]:
    """Point estimate and 95% interval of a cell's success rate: the mean per-episode score
    (subtasks completed in order / K) with the interval BY EPISODE of
    :func:`onis.utils.stats.mean_interval` (bootstrap over the episodes; exact Clopper-Pearson where
    every episode scores 0 or 1 or all score the same).  No episodes: (nan, nan, nan)."""
    from onis.utils.stats import mean_interval

    return mean_interval(scores)


def summarise(results: Sequence[EpisodeResult] | Sequence[dict], keys=("K", "level")) -> list[dict[str, Any]]:
    """Rows of mean score, 95% interval by episode (:func:`mean_ci`; ``ci_method``: which one),
    full-completion rate per group of ``keys``; ``results``: episode results or their records
    (:func:`results_to_records`, the results JSONs' ``episodes``)."""
    get = (lambda r, k: r[k]) if results and isinstance(results[0], dict) else getattr
    groups: dict[tuple, list] = {}
    for r in results:
        groups.setdefault(tuple(get(r, k) for k in keys), []).append(r)
    rows = []
    for key, rs in sorted(groups.items(), key=lambda kv: tuple(str(v) for v in kv[0])):
        scores = [float(get(r, "score")) for r in rs]
        m, lo, hi = mean_ci(scores)
        rows.append({**dict(zip(keys, key)), "episodes": len(rs), "score": m, "ci_low": lo, "ci_high": hi,
                     "ci_method": method_of(scores),
                     "full_completion": float(np.mean([bool(get(r, "success")) for r in rs])),
                     "mean_steps": float(np.mean([get(r, "steps") for r in rs]))})
    return rows


def summarise_runs(runs: Sequence[Sequence[dict]], keys=("K", "level")) -> list[dict[str, Any]]:
    """:func:`summarise` of a cell with one run per training seed (``runs``: each seed's episode
    records, the same episodes): the score is the mean of the seeds' means, the interval the
    two-level bootstrap of :func:`onis.utils.stats.seeds_interval`; ``seeds``: how many runs
    have the cell, ``episodes``: their episodes together.  One run: :func:`summarise`."""
    from onis.utils.stats import seeds_interval

    runs = [r for r in runs if r]
    if len(runs) <= 1:
        return [{**row, "seeds": len(runs)} for row in summarise(runs[0] if runs else [], keys)]
    groups: dict[tuple, list] = {}
    for j, rs in enumerate(runs):
        for r in rs:
            groups.setdefault(tuple(r[k] for k in keys), [[] for _ in runs])[j].append(r)
    rows = []
    order = lambda r: tuple(str(r.get(k)) for k in ("task_id", "episode", "seed"))  # noqa: E731  episode i of each seed
    for key, per in sorted(groups.items(), key=lambda kv: tuple(str(v) for v in kv[0])):
        per = [sorted(rs, key=order) for rs in per if rs]
        pooled = [r for rs in per for r in rs]
        m, lo, hi = seeds_interval([[float(r["score"]) for r in rs] for rs in per])
        rows.append({**dict(zip(keys, key)), "episodes": len(pooled), "seeds": len(per), "score": m, "ci_low": lo,
                     "ci_high": hi, "ci_method": method_of([float(r["score"]) for r in pooled], len(per)),
                     "full_completion": float(np.mean([bool(r["success"]) for r in pooled])),
                     "mean_steps": float(np.mean([r["steps"] for r in pooled]))})
    return rows


def results_to_records(results: Sequence[EpisodeResult]) -> list[dict]:
    return [asdict(r) for r in results]
