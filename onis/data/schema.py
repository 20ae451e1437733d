"""HDF5 layout of the OnIS datasets (schema version 1) and its validator.

One file per dataset unit: a training dynamics config (``kind="train"``), the annotated
subset (``kind="annotated"``), the evaluation demonstrations (``kind="eval_demos"``) or the
validation demonstrations of the train tasks (``kind="val_demos"``).
Layout (robomimic-like; the authoritative description is ``onis/data/SCHEMA.md``)::

    /                      attrs: schema_version (int), kind (train|annotated|eval_demos|val_demos),
                                  env_name, config_id (int; -1 = mixed/none),
                                  dynamics (json: {"m","b","l"} or null when mixed),
                                  params_hash (sha256 of the generating params), onis_version,
                                  subtask_names (json list), render_size, frame_stride
    /data                  attrs: total (steps over all episodes), n_episodes
    /data/demo_<i>         i = 0..n_episodes-1, attrs: task_id, subtasks (json list),
                           instruction, seed, m, b, l, success (bool), n_completed, num_samples
        states             float32 (T, 140)   observation before each action
        actions            float32 (T, 4)     expert action (before the hidden w_t is added)
        subtask_ids        int8    (T,)       stage k in 0..K-1: index into ``subtasks`` of the
                                              subtask being executed at step t
        skill_boundaries   int32   (n_completed,)  steps t whose action completed a subtask
        w                  float32 (T,)       w_t the env added to action t
        frame_index        int32   (F,)       steps whose pre-action observation was rendered
                                              (0, stride, 2*stride, ... < T)
        obs/frames         uint8   (F, S, S, 3)  gzip, one chunk per frame
        subtask_instructions  vlen utf-8 (T,)  ANNOTATED FILES ONLY; only S-OnIS prompt
                                              learning may read it

``validate_file(path)`` checks all of the above and raises ``SchemaError`` with a precise
message; HDF5 errors (truncated / corrupt files) are wrapped into ``SchemaError`` too.
"""
from __future__ import annotations

import json
import os
import zlib
from typing import Any, Dict, List, Optional, Sequence

import numpy as np

import h5py

from onis.utils.errors import BadInput

__all__ = [
    "SCHEMA_VERSION", "KINDS", "STATE_DIM", "STATE_DIMS", "ACTION_DIM", "GZIP_LEVEL", "ROOT_ATTRS",
    "EPISODE_ATTRS", "SchemaError", "validate_file", "write_root_attrs", "write_episode",
    "finalize_file", "demo_key", "demo_keys", "compress_frame", "read_episode",
]

SCHEMA_VERSION = 1
KINDS = ("train", "annotated", "eval_demos", "val_demos")
STATE_DIM = 140                 # the standard scene's state (onis.envs.MultiStageMetaWorld.state_dim)
STATE_DIMS = (STATE_DIM, 208)   # ... and the long-horizon scene's (10 objects: 12 object blocks)
ACTION_DIM = 4
GZIP_LEVEL = 4  # fixed: changing it changes file bytes

ROOT_ATTRS = ("schema_version", "kind", "env_name", "config_id", "dynamics", "params_hash",
              "onis_version", "subtask_names", "render_size", "frame_stride")
EPISODE_ATTRS = ("task_id", "subtasks", "instruction", "seed", "m", "b", "l", "success",
                 "n_completed", "num_samples")
_STR = h5py.string_dtype(encoding="utf-8")


class SchemaError(BadInput):
    """A dataset file does not follow the schema (message names file, object and rule)."""


def demo_key(i: int) -> str:
    return f"demo_{int(i)}"


def demo_keys(n: int) -> List[str]:
    return [demo_key(i) for i in range(n)]


# ----------------------------------------------------------------------------- writing
def _s(x: Any) -> str:
    return str(x)


def write_root_attrs(f: h5py.File, *, kind: str, env_name: str, config_id: int,
                     dynamics: Optional[Dict[str, float]], params_hash: str,
                     onis_version: str, subtask_names: Sequence[str], render_size: int,
                     frame_stride: int) -> None:
    """Write the root attributes in a fixed order (byte-identical files)."""
    if kind not in KINDS:
        raise ValueError(f"kind must be one of {KINDS}, got {kind!r}")
    a = f.attrs
    a["schema_version"] = np.int64(SCHEMA_VERSION)
    a["kind"] = _s(kind)
    a["env_name"] = _s(env_name)
    a["config_id"] = np.int64(config_id)
    a["dynamics"] = json.dumps(dynamics, sort_keys=True)
    a["params_hash"] = _s(params_hash)
    a["onis_version"] = _s(onis_version)
    a["subtask_names"] = json.dumps(list(subtask_names))
    a["render_size"] = np.int64(render_size)
    a["frame_stride"] = np.int64(frame_stride)


def compress_frame(frame: np.ndarray, level: int = GZIP_LEVEL) -> bytes:
    """Deflate one (S, S, 3) uint8 frame exactly as HDF5's gzip filter stores a chunk
    (zlib stream).  Thread-safe and GIL-free, so frames can be compressed in a worker
    thread while the env steps; the chunk is then written with ``write_direct_chunk``."""
    return zlib.compress(np.ascontiguousarray(frame, dtype=np.uint8).tobytes(), level)


def write_episode(data: h5py.Group, index: int, *, task_id: int, subtasks: Sequence[str],
                  instruction: str, seed: int, m: float, b: float, l: float,
                  states: np.ndarray, actions: np.ndarray, subtask_ids: np.ndarray,
                  skill_boundaries: np.ndarray, w: np.ndarray, frame_index: np.ndarray,
                  frames: Optional[np.ndarray] = None,
                  frame_chunks: Optional[Sequence[bytes]] = None, frame_size: int = 0,
                  n_completed: int, success: bool,
                  subtask_instructions: Optional[Sequence[str]] = None,
                  executed_actions: Optional[np.ndarray] = None) -> h5py.Group:
    """Write one episode group ``demo_<index>``.

    Frames come either as an array ``frames`` (F, S, S, 3) or as precompressed chunks
    ``frame_chunks`` (one ``compress_frame`` output per frame, with ``frame_size`` = S)."""
    g = data.create_group(demo_key(index))
    T = int(len(states))
    a = g.attrs
    a["task_id"] = np.int64(task_id)
    a["subtasks"] = json.dumps(list(subtasks))
    a["instruction"] = _s(instruction)
    a["seed"] = np.int64(seed)
    a["m"] = np.float64(m)
    a["b"] = np.float64(b)
    a["l"] = np.float64(l)
    a["success"] = np.bool_(success)
    a["n_completed"] = np.int64(n_completed)
    a["num_samples"] = np.int64(T)
    kw = dict(track_times=False)
    g.create_dataset("states", data=np.asarray(states, np.float32).reshape(T, -1), **kw)
    g.create_dataset("actions", data=np.asarray(actions, np.float32).reshape(T, ACTION_DIM),
                     **kw)
    if executed_actions is not None:   # DART train episodes: the action sent to the env
        g.create_dataset("executed_actions", data=np.asarray(executed_actions, np.float32).reshape(T, ACTION_DIM),
                         **kw)
    g.create_dataset("subtask_ids", data=np.asarray(subtask_ids, np.int8).reshape(T), **kw)
    g.create_dataset("skill_boundaries", data=np.asarray(skill_boundaries, np.int32).reshape(-1),
                     **kw)
    g.create_dataset("w", data=np.asarray(w, np.float32).reshape(T), **kw)
    fi = np.asarray(frame_index, np.int32).reshape(-1)
    g.create_dataset("frame_index", data=fi, **kw)
    obs = g.create_group("obs")
    if frame_chunks is not None:
        F, S = len(frame_chunks), int(frame_size)
        if F != len(fi):
            raise ValueError(f"{len(frame_chunks)} frame chunks for {len(fi)} frame indices")
        ds = obs.create_dataset("frames", shape=(F, S, S, 3), dtype=np.uint8,
                                chunks=(1, S, S, 3), compression="gzip",
                                compression_opts=GZIP_LEVEL, **kw)
        raw = S * S * 3
        for j, c in enumerate(frame_chunks):
            if len(c) < raw:
                ds.id.write_direct_chunk((j, 0, 0, 0), c, filter_mask=0)
            else:  # incompressible: store raw and mark the deflate filter as skipped
                ds.id.write_direct_chunk((j, 0, 0, 0), zlib.decompress(c), filter_mask=1)
    else:
        fr = np.asarray(frames, np.uint8)
        if fr.ndim != 4 or fr.shape[-1] != 3:
            raise ValueError(f"frames must be (F, S, S, 3), got {fr.shape}")
        obs.create_dataset("frames", data=fr, chunks=(1,) + fr.shape[1:], compression="gzip",
                           compression_opts=GZIP_LEVEL, **kw)
    if subtask_instructions is not None:
        txt = [str(x) for x in subtask_instructions]
        if len(txt) != T:
            raise ValueError(f"{len(txt)} subtask instructions for {T} steps")
        g.create_dataset("subtask_instructions", data=np.array(txt, dtype=object), dtype=_STR,
                         **kw)
    return g


def finalize_file(f: h5py.File, total: int, n_episodes: int) -> None:
    d = f["data"]
    d.attrs["total"] = np.int64(total)
    d.attrs["n_episodes"] = np.int64(n_episodes)


def read_episode(g: h5py.Group, fields: Optional[Sequence[str]] = None) -> Dict[str, Any]:
    """Read an episode group into a dict of numpy arrays + its attrs (``attrs`` key).
    ``fields`` selects datasets (``"frames"`` means ``obs/frames``); default all but frames."""
    default = ["states", "actions", "subtask_ids", "skill_boundaries", "w", "frame_index"]
    if "subtask_instructions" in g:
        default.append("subtask_instructions")
    out: Dict[str, Any] = {}
    for k in (fields if fields is not None else default):
        if k == "executed_actions" and k not in g:   # clean episodes: executed = recorded
            out[k] = g["actions"][()]
        elif k == "frames":
            out[k] = g["obs/frames"][()]
        elif k == "subtask_instructions":
            out[k] = [x.decode("utf-8") if isinstance(x, bytes) else str(x)
                      for x in g[k][()]]
        else:
            out[k] = g[k][()]
    at = {}
    for k, v in g.attrs.items():
        if k == "subtasks":
            v = json.loads(v)
        elif isinstance(v, np.generic):
            v = v.item()
        at[k] = v
    out["attrs"] = at
    return out


# ----------------------------------------------------------------------------- validation
def _fail(path: str, where: str, msg: str) -> None:
    raise SchemaError(f"{path}: {where}: {msg}")


def _attr(path: str, obj: Any, where: str, name: str) -> Any:
    if name not in obj.attrs:
        _fail(path, where, f"missing attribute {name!r}")
    return obj.attrs[name]


def _json_attr(path: str, obj: Any, where: str, name: str) -> Any:
    v = _attr(path, obj, where, name)
    if isinstance(v, bytes):
        v = v.decode("utf-8")
    try:
        return json.loads(v)
    except Exception as e:
        _fail(path, where, f"attribute {name!r} is not valid JSON ({e})")


def _int_attr(path: str, obj: Any, where: str, name: str) -> int:
    v = _attr(path, obj, where, name)
    if not isinstance(v, (int, np.integer)) or isinstance(v, (bool, np.bool_)):
        _fail(path, where, f"attribute {name!r} must be an integer, got {type(v).__name__}")
    return int(v)


def _float_attr(path: str, obj: Any, where: str, name: str) -> float:
    v = _attr(path, obj, where, name)
    if not isinstance(v, (float, int, np.floating, np.integer)) or isinstance(v, (bool, np.bool_)):
        _fail(path, where, f"attribute {name!r} must be a number, got {type(v).__name__}")
    if not np.isfinite(v):
        _fail(path, where, f"attribute {name!r} is not finite ({v})")
    return float(v)


def _str_attr(path: str, obj: Any, where: str, name: str) -> str:
    v = _attr(path, obj, where, name)
    if isinstance(v, bytes):
        v = v.decode("utf-8")
    if not isinstance(v, str):
        _fail(path, where, f"attribute {name!r} must be a string, got {type(v).__name__}")
    return v


def _dset(path: str, g: h5py.Group, where: str, name: str, dtype: Any,
          shape: Sequence[Optional[int]]) -> h5py.Dataset:
    if name not in g:
        _fail(path, where, f"missing dataset {name!r}")
    d = g[name]
    if not isinstance(d, h5py.Dataset):
        _fail(path, where, f"{name!r} is not a dataset")
    if dtype is _STR:
        if h5py.check_string_dtype(d.dtype) is None:
            _fail(path, where, f"dataset {name!r} must be variable-length strings, got {d.dtype}")
    elif d.dtype != np.dtype(dtype):
        _fail(path, where, f"dataset {name!r} has dtype {d.dtype}, expected {np.dtype(dtype)}")
    if len(d.shape) != len(shape) or any(s is not None and s != ds
                                         for s, ds in zip(shape, d.shape)):
        exp = "(" + ", ".join("?" if s is None else str(s) for s in shape) + ")"
        _fail(path, where, f"dataset {name!r} has shape {d.shape}, expected {exp}")
    return d


def _validate_episode(path: str, g: h5py.Group, where: str, kind: str, S: int,
                      stride: int, deep: bool) -> int:
    for k in EPISODE_ATTRS:
        _attr(path, g, where, k)
    _int_attr(path, g, where, "task_id")
    subtasks = _json_attr(path, g, where, "subtasks")
    if not isinstance(subtasks, list) or not subtasks or not all(isinstance(s, str)
                                                                 for s in subtasks):
        _fail(path, where, "attribute 'subtasks' must be a non-empty JSON list of strings")
    K = len(subtasks)
    if not _str_attr(path, g, where, "instruction").strip():
        _fail(path, where, "attribute 'instruction' is empty")
    _int_attr(path, g, where, "seed")
    for k in ("m", "b", "l"):
        _float_attr(path, g, where, k)
    succ = g.attrs["success"]
    if not isinstance(succ, (bool, np.bool_)):
        _fail(path, where, f"attribute 'success' must be bool, got {type(succ).__name__}")
    nc = _int_attr(path, g, where, "n_completed")
    T = _int_attr(path, g, where, "num_samples")
    if T < 1:
        _fail(path, where, f"num_samples must be >= 1, got {T}")
    if not 0 <= nc <= K:
        _fail(path, where, f"n_completed={nc} outside [0, K={K}]")
    if bool(succ) != (nc == K):
        _fail(path, where, f"success={bool(succ)} disagrees with n_completed={nc}, K={K}")

    states = _dset(path, g, where, "states", np.float32, (None, None))
    if states.shape[1] not in STATE_DIMS:
        _fail(path, where, f"'states' has {states.shape[1]} columns; a scene's state has one of {list(STATE_DIMS)}")
    actions = _dset(path, g, where, "actions", np.float32, (None, ACTION_DIM))
    sid = _dset(path, g, where, "subtask_ids", np.int8, (None,))
    sb = _dset(path, g, where, "skill_boundaries", np.int32, (None,))
    w = _dset(path, g, where, "w", np.float32, (None,))
    fi = _dset(path, g, where, "frame_index", np.int32, (None,))
    if "obs" not in g or not isinstance(g["obs"], h5py.Group):
        _fail(path, where, "missing group 'obs'")
    frames = _dset(path, g["obs"], where + "/obs", "frames", np.uint8, (None, S, S, 3))
    lengths = [("states", states), ("actions", actions), ("subtask_ids", sid), ("w", w)]
    if "executed_actions" in g:
        lengths.append(("executed_actions", _dset(path, g, where, "executed_actions", np.float32, (None, ACTION_DIM))))
    for name, d in lengths:
        if d.shape[0] != T:
            _fail(path, where, f"lengths disagree: {name} has {d.shape[0]} rows, "
                               f"num_samples={T}")
    if sb.shape[0] != nc:
        _fail(path, where, f"lengths disagree: skill_boundaries has {sb.shape[0]} entries, "
                           f"n_completed={nc}")
    if frames.shape[0] != fi.shape[0]:
        _fail(path, where, f"lengths disagree: obs/frames has {frames.shape[0]} frames, "
                           f"frame_index has {fi.shape[0]}")
    if fi.shape[0] < 1:
        _fail(path, where, "no frames (frame_index is empty)")
    if kind == "annotated":
        si = _dset(path, g, where, "subtask_instructions", _STR, (None,))
        if si.shape[0] != T:
            _fail(path, where, f"lengths disagree: subtask_instructions has {si.shape[0]} rows, "
                               f"num_samples={T}")
        txt = si[()]
        if any(len(x) == 0 for x in txt):
            _fail(path, where, "empty subtask instruction")

    # values
    fiv = fi[()]
    if fiv[0] != 0:
        _fail(path, where, f"frame_index[0]={fiv[0]}, expected 0")
    if np.any(fiv < 0) or np.any(fiv >= T):
        bad = fiv[(fiv < 0) | (fiv >= T)][0]
        _fail(path, where, f"frame_index out of range: {bad} not in [0, {T})")
    if np.any(np.diff(fiv) <= 0):
        _fail(path, where, "frame_index is not strictly increasing")
    if not np.array_equal(fiv, np.arange(0, T, stride)):
        _fail(path, where, f"frame_index is not every frame_stride={stride} steps of T={T}")
    sidv = sid[()]
    if np.any(sidv < 0) or np.any(sidv >= K):
        _fail(path, where, f"subtask_ids out of range [0, {K})")
    if np.any(np.diff(sidv.astype(np.int64)) < 0):
        _fail(path, where, "subtask_ids decrease (stages must be monotone)")
    sbv = sb[()]
    if np.any(sbv < 0) or np.any(sbv >= T):
        _fail(path, where, f"skill_boundaries out of range [0, {T})")
    if np.any(np.diff(sbv) <= 0):
        _fail(path, where, "skill_boundaries not strictly increasing")
    for name, d in (("states", states), ("actions", actions), ("w", w)):
        if not np.all(np.isfinite(d[()])):
            _fail(path, where, f"dataset {name!r} contains non-finite values")
    # read frames (first and last always; all when deep) to surface lost chunks
    sel = range(frames.shape[0]) if deep else sorted({0, frames.shape[0] - 1})
    for j in sel:
        frames[j]
    return T


def validate_file(path: str, deep: bool = False) -> None:
    """Validate a dataset file against schema version ``SCHEMA_VERSION``.

    Raises ``SchemaError`` naming the offending object.  ``deep=True`` also decompresses
    every frame (default: first and last frame per episode)."""
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise SchemaError(f"{path}: file does not exist")
    try:
        with h5py.File(path, "r") as f:
            _validate_open(path, f, deep)
    except SchemaError:
        raise
    except (OSError, KeyError, ValueError, RuntimeError, TypeError) as e:
        raise SchemaError(f"{path}: unreadable or corrupt HDF5 ({type(e).__name__}: {e})") from e


def _validate_open(path: str, f: h5py.File, deep: bool) -> None:
    for k in ROOT_ATTRS:
        _attr(path, f, "/", k)
    ver = _int_attr(path, f, "/", "schema_version")
    if ver != SCHEMA_VERSION:
        _fail(path, "/", f"schema_version={ver}, this code reads {SCHEMA_VERSION}")
    kind = _str_attr(path, f, "/", "kind")
    if kind not in KINDS:
        _fail(path, "/", f"kind={kind!r} not in {KINDS}")
    _str_attr(path, f, "/", "env_name")
    _int_attr(path, f, "/", "config_id")
    dyn = _json_attr(path, f, "/", "dynamics")
    if dyn is not None and not (isinstance(dyn, dict) and {"m", "b", "l"} <= set(dyn)):
        _fail(path, "/", "attribute 'dynamics' must be null or a JSON object with m, b, l")
    _str_attr(path, f, "/", "params_hash")
    _str_attr(path, f, "/", "onis_version")
    _json_attr(path, f, "/", "subtask_names")
    S = _int_attr(path, f, "/", "render_size")
    stride = _int_attr(path, f, "/", "frame_stride")
    if S < 1 or stride < 1:
        _fail(path, "/", f"render_size={S} and frame_stride={stride} must be >= 1")
    if "data" not in f or not isinstance(f["data"], h5py.Group):
        _fail(path, "/", "missing group 'data'")
    data = f["data"]
    total = _int_attr(path, data, "/data", "total")
    n = _int_attr(path, data, "/data", "n_episodes")
    keys = set(data.keys())
    expected = set(demo_keys(n))
    if keys != expected:
        extra = sorted(keys - expected)
        missing = sorted(expected - keys, key=lambda k: int(k.split("_")[1]))
        _fail(path, "/data", f"episode groups disagree with n_episodes={n}: "
                             f"missing {missing[:5]}, unexpected {extra[:5]}")
    steps = 0
    for k in demo_keys(n):
        g = data[k]
        if not isinstance(g, h5py.Group):
            _fail(path, f"/data/{k}", "is not a group")
        steps += _validate_episode(path, g, f"/data/{k}", kind, S, stride, deep)
    if steps != total:
        _fail(path, "/data", f"attribute total={total} but episodes hold {steps} steps")
