"""Expert dataset generation (HDF5, schema in ``onis/data/schema.py`` / ``SCHEMA.md``).

Three entry points, called by the CLI:

* ``generate_config_dataset(cfg, config_id, out_path)``: the 16 train tasks x
  ``data.episodes_per_task`` episodes in training dynamics config ``config_id``
  (``m = dynamics.train_m[config_id]``, b = 0, l = m; falls back to
  ``onis.envs.training_configs()`` when ``dynamics.train_m`` is absent).
* ``generate_annotated(cfg, out_path)``: ``data.annotated_episodes`` episodes carrying
  subtask-level instructions per step.  Episode i uses train task ``train_tasks[i % 16]``
  and config ``config_ids[i % n_configs]`` (``data.config_ids`` or all 13); because 16 and
  13 are coprime, the first 208 episodes are all distinct (task, config) pairs.
* ``generate_val_demos(cfg, out_path)``: the validation split, demonstrations of the TRAIN
  tasks at training dynamics with their own seeds (model selection only).
* ``generate_eval_demos(cfg, out_path)``: ``data.eval_demos_per_task`` demonstrations of each
  of the 8 eval tasks, stationary dynamics m = b = l = 0.

Determinism: every episode's seed is ``derive_seed(data.seed, kind, config_id, task_id,
episode)`` (numpy ``SeedSequence``; kind 0 = train, 1 = annotated, 2 = eval_demos, so the
three kinds never share seeds); files hold no timestamps (``track_times=False``), attributes
are written in a fixed order and frames are deflated at a fixed level, so the same params
give byte-identical files.  Files are written to ``<out>.<pid>.tmp`` and renamed into place,
so a killed job leaves no half-written output.

Frames are deflated in one worker thread while the env steps (``ONIS_COMPRESS_THREADS=0``
turns that off; the bytes are the same either way).  ``ONIS_NO_PROGRESS=1`` hides tqdm.

``data.expert_noise`` > 0 (DART, train data only; :func:`run_episode`): the executed action is the
expert's plus Gaussian noise (an AR(1) process with coefficient ``data.expert_noise_rho`` per
step: 0 white, near 1 a slowly drifting bias), the recorded action (``actions``) the clean one;
the executed action is kept too (``executed_actions``).  Annotated episodes, validation and eval
demonstrations are always clean.

Episodes the expert fails are kept (``success=False``); ``onis.data.stats`` reports the
expert's success.  Optional key ``data.task_ids`` restricts the train tasks (a subset of
``TRAIN_TASK_IDS``; tiny profiles).
"""
from __future__ import annotations

import contextlib
import hashlib
import inspect
import json
import os
import time
from collections.abc import Mapping
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any, Dict, Iterator, List, Optional, Sequence, Tuple

import numpy as np

import h5py

from onis.constants import scene_of, task_set

from . import schema
from .instructions import episode_instruction, subtask_instruction

__all__ = [
    "generate_config_dataset", "generate_annotated", "generate_eval_demos", "derive_seed",
    "train_dynamics", "task_list", "train_task_ids", "scene_task_ids", "config_ids", "run_episode",
    "EpisodeRecord", "make_env", "params_hash",
]

# 3: the domain CLIP corpus (onis.clip.domain): its own episodes, never an OnIS dataset's
KIND_CODES = {"train": 0, "annotated": 1, "eval_demos": 2, "domain_corpus": 3, "val_demos": 4}


# ----------------------------------------------------------------------------- config access
def _plain(x: Any) -> Any:
    """Convert a Config / mapping / sequence into plain JSON-able python objects."""
    for attr in ("to_dict", "as_dict", "dict"):
        fn = getattr(x, attr, None)
        if callable(fn) and not isinstance(x, (dict, list, tuple, str)):
            try:
                x = fn()
                break
            except TypeError:
                pass
    if isinstance(x, Mapping) or (hasattr(x, "keys") and hasattr(x, "__getitem__")
                                  and not isinstance(x, (str, bytes))):
        return {str(k): _plain(x[k]) for k in sorted(x.keys(), key=str)}
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    return x


def params_hash(cfg: Any, kind: str, extra: Optional[Dict[str, Any]] = None) -> str:
    """sha256 of the params that determine a file's content (env, data, dynamics.train_m)."""
    data = dict(_plain(cfg.data))
    if kind == "train":
        data.pop("config_ids", None)  # one config's file does not depend on the others
    if kind == "eval_demos":
        data.pop("config_ids", None)
    blob = {
        "schema_version": schema.SCHEMA_VERSION,
        "kind": kind,
        "env": _plain(cfg.env),
        "data": data,
        "train_m": None if kind == "eval_demos" else _plain(cfg.dynamics.train_m),
        "extra": _plain(extra or {}),
    }
    return hashlib.sha256(json.dumps(blob, sort_keys=True, separators=(",", ":"))
                          .encode()).hexdigest()


def _onis_version() -> str:
    try:
        import onis  # type: ignore

        v = getattr(onis, "__version__", None)
        if v:
            return str(v)
    except Exception:  # pragma: no cover
        pass
    try:
        from importlib.metadata import version

        return version("onis")
    except Exception:
        return "0+unknown"


# ----------------------------------------------------------------------------- env glue
def _env_api(api: Any = None) -> Any:
    if api is not None:
        return api
    import onis.envs as envs  # noqa: WPS433 (deferred: heavy import)

    return envs


def derive_seed(base_seed: int, kind: str, config_id: int, task_id: int, episode: int) -> int:
    """Deterministic 31-bit episode seed from (data.seed, kind, config_id, task_id, episode)."""
    ss = np.random.SeedSequence([int(base_seed) & 0xFFFFFFFF, KIND_CODES[kind],
                                 int(config_id) + 1, int(task_id), int(episode) + 1])
    return int(ss.generate_state(1, dtype=np.uint32)[0] & 0x7FFFFFFF)


def train_dynamics(cfg: Any, api: Any = None) -> List[Any]:
    """The training dynamics configs: ``DynamicsParams(m, b=0, l=m)`` per ``dynamics.train_m`` value."""
    api = _env_api(api)
    return [api.DynamicsParams(m=float(m), b=0.0, l=float(m)) for m in cfg.dynamics.train_m]


def config_ids(cfg: Any, api: Any = None) -> List[int]:
    """``data.config_ids`` (indices into ``dynamics.train_m``)."""
    n = len(train_dynamics(cfg, api))
    ids = [int(i) for i in cfg.data.config_ids]
    bad = [i for i in ids if not 0 <= i < n]
    if bad:
        raise ValueError(f"data.config_ids {bad} out of range [0, {n})")
    return ids


def task_list(cfg: Any, api: Any = None) -> Dict[int, Tuple[str, ...]]:
    """The scene's tasks, id -> ordered subtasks (``onis.constants.task_set``; the standard
    scene: ``onis.envs.TASKS``, with the names renamed when ``env.subtasks`` replaces
    ``DEFAULT_SUBTASKS`` position-wise -- task ids stay the same orders)."""
    api = _env_api(api)
    ts = task_set(cfg)
    if ts.scene != "standard":
        return dict(ts.tasks)
    tasks = {i: tuple(t) for i, t in enumerate(api.TASKS)}
    names = cfg.env.subtasks
    default = tuple(getattr(api, "DEFAULT_SUBTASKS", ()))
    if tuple(names) == default or not default:
        return tasks
    names = tuple(str(n) for n in names)
    if len(names) != len(default):
        raise ValueError(f"env.subtasks has {len(names)} names, DEFAULT_SUBTASKS {len(default)}")
    ren = dict(zip(default, names))
    return {i: tuple(ren.get(s, s) for s in t) for i, t in tasks.items()}


def train_task_ids(cfg: Any, api: Any = None) -> List[int]:
    """The scene's train task ids (``data.task_ids``: a subset of them)."""
    allowed = scene_task_ids(cfg, "train", api)
    sel = cfg.data.task_ids
    if sel is None:
        return allowed
    sel = [int(i) for i in sel]
    bad = [i for i in sel if i not in allowed]
    if bad:
        raise ValueError(f"data.task_ids {bad} are not train tasks {allowed}")
    return sel


def scene_task_ids(cfg: Any, split: str, api: Any = None) -> List[int]:
    """Every ``split`` ("train" | "eval") task id of the config's scene (the standard scene's from
    ``api``, which tests may replace)."""
    if scene_of(cfg) != "standard":
        ts = task_set(cfg)
        return list(ts.train_ids if split == "train" else ts.eval_ids)
    api = _env_api(api)
    return [int(i) for i in (api.TRAIN_TASK_IDS if split == "train" else api.EVAL_TASK_IDS)]


def make_env(api: Any, cfg: Any, subtasks: Sequence[str], dynamics: Any, seed: int,
             **extra: Any) -> Any:
    """Construct ``MultiStageMetaWorld``, passing every ``env.*`` key its constructor accepts
    (w_scale, jitter, max_steps_per_subtask, camera, ...); if it takes ``max_steps`` but not
    ``max_steps_per_subtask``, ``max_steps = K * max_steps_per_subtask``; ``extra``: further
    constructor arguments (e.g. ``visual_shift``)."""
    cls = api.MultiStageMetaWorld
    try:
        params = inspect.signature(cls).parameters
    except (TypeError, ValueError):  # pragma: no cover
        params = {}
    var_kw = any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values())
    accepts = (lambda k: True) if var_kw else (lambda k: k in params)
    kw: Dict[str, Any] = dict(subtasks=tuple(subtasks), dynamics=dynamics,
                              render_size=cfg.data.render_size)
    env_cfg = _plain(cfg.env)
    for k, v in env_cfg.items():
        if k in ("subtasks", "dynamics", "render_size", "seed") or not accepts(k):
            continue
        kw[k] = v
    mps = env_cfg.get("max_steps_per_subtask")
    if mps is not None and "max_steps_per_subtask" not in kw and "max_steps" in params:
        kw["max_steps"] = int(mps) * len(subtasks)
    if "seed" in params or var_kw:
        kw["seed"] = int(seed)
    kw.update(extra)
    return cls(**kw)


# ----------------------------------------------------------------------------- one episode
@dataclass
class EpisodeRecord:
    states: np.ndarray
    actions: np.ndarray
    subtask_ids: np.ndarray
    skill_boundaries: np.ndarray
    w: np.ndarray
    frame_index: np.ndarray
    frame_chunks: List[bytes]
    frame_size: int
    n_completed: int
    success: bool
    K: int
    executed: Optional[np.ndarray] = None   # (T, 4) the action sent to the env (DART: with the noise)
    extra: Dict[str, Any] = field(default_factory=dict)

    @property
    def T(self) -> int:
        return int(len(self.states))


def _n_completed(info: Mapping, fallback: int) -> int:
    if "n_completed" in info:
        return int(info["n_completed"])
    if "stage" in info:
        return int(info["stage"])
    return fallback


def run_episode(env: Any, expert_cls: Any, seed: int, frame_stride: int,
                pool: Optional[ThreadPoolExecutor] = None, render: bool = True, noise: float = 0.0,
                noise_rho: float = 0.0) -> EpisodeRecord:
    """Roll the expert out until terminated or truncated; render every ``frame_stride``
    steps (the pre-action observation, step 0 included) and deflate frames (in ``pool``
    when given, overlapping with stepping).

    ``noise`` (``data.expert_noise``, DART, Laskey et al. 2017): the EXECUTED arm action is
    ``clip(a + N(0, noise^2 I_3), -1, 1)`` (gripper untouched), the RECORDED action the clean
    expert action ``a``: the data visit states off the expert's path, labelled with how the
    expert recovers from them.  The noise is drawn from ``seed`` (same params, same data).

    ``noise_rho`` (``data.expert_noise_rho``): the noise is the AR(1) process
    ``n_t = rho n_{t-1} + sqrt(1 - rho^2) e_t``, ``e_t ~ N(0, noise^2 I_3)`` (stationary std
    ``noise``; ``rho = 0`` gives white noise, the same draws as before the option existed).  The
    arm low-pass filters white noise (the hand follows the mocap target over several steps), so
    white noise barely moves it; a correlated one drifts it like a misjudged w_t would.  The
    record keeps the executed action (``executed_actions``): what the dynamics encoder sees."""
    rng = np.random.default_rng([int(seed), 0xDA27]) if noise > 0 else None
    rho = float(noise_rho)
    n_t = np.zeros(3)
    obs, info = env.reset(seed=int(seed))
    expert = expert_cls(env)
    if hasattr(expert, "reset"):
        try:
            expert.reset()
        except TypeError:  # pragma: no cover
            pass
    K = int(getattr(env, "K", len(env.subtasks)))
    states, actions, executed_all, sids, ws, fidx, chunks, bounds = [], [], [], [], [], [], [], []
    nc = _n_completed(info, 0)
    size = 0
    t = 0
    while True:
        if render and t % frame_stride == 0:
            fr = env.render()
            fr = np.ascontiguousarray(fr)
            if fr.dtype != np.uint8 or fr.ndim != 3 or fr.shape[2] != 3 or fr.shape[0] != fr.shape[1]:
                raise ValueError(f"env.render() returned {fr.dtype} {fr.shape}, "
                                 "expected uint8 (S, S, 3)")
            size = fr.shape[0]
            chunks.append(pool.submit(schema.compress_frame, fr) if pool is not None
                          else schema.compress_frame(fr))
            fidx.append(t)
        a = np.asarray(expert.act(obs, info), dtype=np.float32).reshape(schema.ACTION_DIM)
        states.append(np.asarray(obs, dtype=np.float32).reshape(-1))
        actions.append(a)
        sids.append(min(max(nc, 0), K - 1))
        w_next = info.get("w", 0.0)
        executed = a
        if rng is not None:
            n_t = rho * n_t + np.sqrt(1.0 - rho * rho) * rng.normal(0.0, noise, 3) if rho else rng.normal(0.0, noise, 3)
            executed = a.copy()
            executed[:3] = np.clip(a[:3] + n_t, -1.0, 1.0)
        executed_all.append(executed)
        obs, reward, terminated, truncated, info = env.step(executed)
        ws.append(float(info.get("w_applied", w_next)))
        nc_new = _n_completed(info, nc + int(reward))
        if nc_new > nc:
            bounds.append(t)
        nc = nc_new
        t += 1
        if terminated or truncated:
            break
    if pool is not None:
        chunks = [c.result() for c in chunks]
    success = bool(info.get("success", nc >= K))
    return EpisodeRecord(
        states=np.stack(states), actions=np.stack(actions), executed=np.stack(executed_all).astype(np.float32),
        subtask_ids=np.asarray(sids, np.int8), skill_boundaries=np.asarray(bounds, np.int32),
        w=np.asarray(ws, np.float32), frame_index=np.asarray(fidx, np.int32),
        frame_chunks=chunks, frame_size=size, n_completed=int(nc), success=success, K=K)


# ----------------------------------------------------------------------------- files
@contextlib.contextmanager
def _atomic_h5(out_path: str) -> Iterator[h5py.File]:
    """Write an HDF5 file at a temp path beside ``out_path``; rename on success only."""
    from onis.utils.io import atomic_path

    with atomic_path(out_path) as tmp:
        with h5py.File(tmp, "w") as f:
            yield f


@dataclass
class _Spec:
    task_id: int
    subtasks: Tuple[str, ...]
    dynamics: Any
    seed: int
    env_seed: int
    key: Tuple[Any, ...]  # env reuse key


def _dyn_dict(d: Any) -> Dict[str, float]:
    """(m, b, l) of a DynamicsParams; ``l=None`` means l = m (w_0 = m)."""
    m = float(d.m)
    l = getattr(d, "l", None)
    return {"m": m, "b": float(getattr(d, "b", 0.0) or 0.0), "l": m if l is None else float(l)}


def _progress(total: int, desc: str):
    from onis.utils.progress import progress

    return progress(total=total, desc=desc, unit="ep")


def _write(cfg: Any, api: Any, out_path: str, kind: str, specs: Sequence[_Spec],
           config_id: int, dynamics: Optional[Dict[str, float]], annotate: bool,
           hash_extra: Optional[Dict[str, Any]] = None, desc: str = "") -> Dict[str, Any]:
    stride, render_size = cfg.data.frame_stride, cfg.data.render_size
    t0 = time.perf_counter()
    total_steps = total_frames = 0
    frac, full = [], []
    bar = _progress(len(specs), desc or kind)
    env = None
    env_key = None
    env_name = getattr(api.MultiStageMetaWorld, "__name__", "MultiStageMetaWorld")
    pool = ThreadPoolExecutor(max_workers=1) if int(
        os.environ.get("ONIS_COMPRESS_THREADS", "1")) > 0 else None
    try:
        with _atomic_h5(out_path) as f:
            schema.write_root_attrs(
                f, kind=kind, env_name=env_name, config_id=config_id, dynamics=dynamics,
                params_hash=params_hash(cfg, kind, hash_extra), onis_version=_onis_version(),
                subtask_names=list(dict.fromkeys(s for sp in specs for s in sp.subtasks)),
                render_size=render_size, frame_stride=stride)
            data = f.create_group("data")
            for i, sp in enumerate(specs):
                if env is None or env_key != sp.key:
                    if env is not None and hasattr(env, "close"):
                        env.close()
                    env = make_env(api, cfg, sp.subtasks, sp.dynamics, sp.env_seed)
                    env_key = sp.key
                rec = run_episode(env, api.Expert, sp.seed, stride, pool,
                                  noise=float(cfg.data.expert_noise) if kind == "train" else 0.0,
                                  noise_rho=float(cfg.data.expert_noise_rho))
                if rec.frame_size != render_size:
                    raise ValueError(f"env rendered {rec.frame_size}px frames, "
                                     f"data.render_size={render_size}")
                subs = tuple(env.subtasks) if hasattr(env, "subtasks") else sp.subtasks
                dd = _dyn_dict(sp.dynamics)
                schema.write_episode(
                    data, i, task_id=sp.task_id, subtasks=subs,
                    instruction=episode_instruction(subs), seed=sp.seed,
                    m=dd["m"], b=dd["b"], l=dd["l"], states=rec.states, actions=rec.actions,
                    executed_actions=(rec.executed if rec.executed is not None
                                      and not np.array_equal(rec.executed, rec.actions) else None),
                    subtask_ids=rec.subtask_ids, skill_boundaries=rec.skill_boundaries,
                    w=rec.w, frame_index=rec.frame_index, frame_chunks=rec.frame_chunks,
                    frame_size=rec.frame_size, n_completed=rec.n_completed,
                    success=rec.success,
                    subtask_instructions=([subtask_instruction(subs[k])
                                           for k in rec.subtask_ids] if annotate else None))
                total_steps += rec.T
                total_frames += len(rec.frame_index)
                frac.append(rec.n_completed / rec.K)
                full.append(float(rec.success))
                if bar is not None:
                    bar.update(1)
                    bar.set_postfix(steps=total_steps, succ=f"{np.mean(frac):.2f}",
                                    refresh=False)
            schema.finalize_file(f, total_steps, len(specs))
    finally:
        if bar is not None:
            bar.close()
        if pool is not None:
            pool.shutdown(wait=True)
        if env is not None and hasattr(env, "close"):
            with contextlib.suppress(Exception):
                env.close()
    dt = time.perf_counter() - t0
    return {
        "path": os.fspath(out_path), "kind": kind, "config_id": int(config_id),
        "dynamics": dynamics, "episodes": len(specs), "steps": int(total_steps),
        "frames": int(total_frames),
        "expert_success": float(np.mean(frac)) if frac else float("nan"),
        "full_success": float(np.mean(full)) if full else float("nan"),
        "seconds": dt, "steps_per_s": total_steps / dt if dt > 0 else float("nan"),
    }


# ----------------------------------------------------------------------------- entry points
def generate_config_dataset(cfg: Any, config_id: int, out_path: str, *,
                            _env_api_override: Any = None) -> Dict[str, Any]:
    """Expert episodes of the train tasks in training dynamics config ``config_id``."""
    api = _env_api(_env_api_override)
    dyns = train_dynamics(cfg, api)
    config_id = int(config_id)
    if not 0 <= config_id < len(dyns):
        raise ValueError(f"config_id {config_id} out of range [0, {len(dyns)})")
    dyn = dyns[config_id]
    tasks = task_list(cfg, api)
    base = cfg.data.seed
    n_ep = cfg.data.episodes_per_task
    specs = [
        _Spec(task_id=tid, subtasks=tasks[tid], dynamics=dyn,
              seed=derive_seed(base, "train", config_id, tid, e),
              env_seed=derive_seed(base, "train", config_id, tid, -1), key=(tid,))
        for tid in train_task_ids(cfg, api) for e in range(n_ep)
    ]
    return _write(cfg, api, out_path, "train", specs, config_id, _dyn_dict(dyn), False,
                  hash_extra={"config_id": config_id}, desc=f"config {config_id}")


def generate_annotated(cfg: Any, out_path: str, *, _env_api_override: Any = None
                       ) -> Dict[str, Any]:
    """The annotated subset: episodes with per-step subtask-level instructions."""
    api = _env_api(_env_api_override)
    dyns = train_dynamics(cfg, api)
    cids = config_ids(cfg, api)
    tids = train_task_ids(cfg, api)
    tasks = task_list(cfg, api)
    base = cfg.data.seed
    n = cfg.data.annotated_episodes
    specs = []
    for i in range(n):
        tid, cid = tids[i % len(tids)], cids[i % len(cids)]
        specs.append(_Spec(task_id=tid, subtasks=tasks[tid], dynamics=dyns[cid],
                           seed=derive_seed(base, "annotated", cid, tid, i),
                           env_seed=derive_seed(base, "annotated", cid, tid, -1),
                           key=(tid, cid)))
    return _write(cfg, api, out_path, "annotated", specs, -1, None, True,
                  hash_extra={"config_ids": cids}, desc="annotated")


def generate_eval_demos(cfg: Any, out_path: str, *, _env_api_override: Any = None
                        ) -> Dict[str, Any]:
    """Demonstrations of the eval tasks in stationary dynamics (m = b = l = 0)."""
    api = _env_api(_env_api_override)
    tasks = task_list(cfg, api)
    base = cfg.data.seed
    n = cfg.data.eval_demos_per_task
    dyn = api.DynamicsParams(m=0.0, b=0.0, l=0.0)
    specs = [
        _Spec(task_id=int(tid), subtasks=tasks[int(tid)], dynamics=dyn,
              seed=derive_seed(base, "eval_demos", -1, int(tid), e),
              env_seed=derive_seed(base, "eval_demos", -1, int(tid), -1), key=(int(tid),))
        for tid in scene_task_ids(cfg, "eval", api) for e in range(n)
    ]
    return _write(cfg, api, out_path, "eval_demos", specs, -1, _dyn_dict(dyn), False,
                  desc="eval demos")


def generate_val_demos(cfg: Any, out_path: str, *, _env_api_override: Any = None
                       ) -> Dict[str, Any]:
    """The VALIDATION split: ``data.val_demos_per_task`` demonstrations (video and instruction)
    of each TRAIN task at the training dynamics (demo e of task t: config
    ``data.config_ids[(t + e) % n]``), with their own seeds (kind ``val_demos``).  Every model
    and design choice (decoding, penalties, thresholds, checkpoints) is made on these; the
    eval-task demonstrations are read only by the final evaluation stages."""
    api = _env_api(_env_api_override)
    dyns = train_dynamics(cfg, api)
    cids = config_ids(cfg, api)
    tasks = task_list(cfg, api)
    base = cfg.data.seed
    n = cfg.data.val_demos_per_task
    specs = []
    for tid in train_task_ids(cfg, api):
        for e in range(n):
            cid = cids[(int(tid) + e) % len(cids)]
            specs.append(_Spec(task_id=int(tid), subtasks=tasks[int(tid)], dynamics=dyns[cid],
                               seed=derive_seed(base, "val_demos", cid, int(tid), e),
                               env_seed=derive_seed(base, "val_demos", cid, int(tid), -1), key=(int(tid), cid)))
    return _write(cfg, api, out_path, "val_demos", specs, -1, None, False,
                  hash_extra={"config_ids": cids}, desc="validation demos")
