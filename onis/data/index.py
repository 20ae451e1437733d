"""The dataset index: the one view of the generated data that downstream stages use.

``build_index(paths, out_path)`` validates every HDF5 file (``schema.validate_file``) and
writes a JSON index::

    {"index_version": 1, "schema_version": 1,
     "files": [{"path": <relative to the index's folder>, "kind", "sha256", "size_bytes",
                "config_id", "m" (null for the mixed annotated file), "dynamics",
                "params_hash", "render_size", "frame_stride",
                "episodes": n, "steps": total T, "frames": total F,
                "episode_list": [{"key": "demo_0", "task_id", "length", "frames",
                                  "success", "n_completed", "K", "m", "b", "l", "seed",
                                  "instruction", "subtasks"}, ...]}, ...],
     "totals": {"files", "episodes", "steps", "frames"}}

Files are sorted by (kind, config_id, path) so the index does not depend on input order;
there are no timestamps.  At most one train file per config_id.

``DatasetIndex(index_path)`` loads it.  **Iterating a ``DatasetIndex`` yields the TRAIN
episodes only** (so that eval-task demonstrations and annotated labels never leak into
training by accident); use ``episodes(kind="annotated")`` / ``episodes(kind="eval_demos")``
explicitly.  Each item is an ``EpisodeRef``; ``ref.load(fields)`` reads its arrays.
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass
from typing import Any, Dict, Iterable, Iterator, List, Optional, Sequence

import h5py

from onis.utils.io import file_sha256

from . import schema

__all__ = ["INDEX_VERSION", "build_index", "DatasetIndex", "EpisodeRef", "file_sha256"]

INDEX_VERSION = 1




def _s(v: Any) -> Any:
    if isinstance(v, bytes):
        return v.decode("utf-8")
    if hasattr(v, "item"):
        return v.item()
    return v


def _describe(path: str, index_dir: str) -> Dict[str, Any]:
    schema.validate_file(path)
    with h5py.File(path, "r") as f:
        a = f.attrs
        kind = _s(a["kind"])
        dyn = json.loads(_s(a["dynamics"]))
        eps = []
        data = f["data"]
        for key in schema.demo_keys(int(data.attrs["n_episodes"])):
            g = data[key]
            ga = g.attrs
            subtasks = json.loads(_s(ga["subtasks"]))
            eps.append({
                "key": key, "task_id": int(ga["task_id"]), "length": int(ga["num_samples"]),
                "frames": int(g["frame_index"].shape[0]), "success": bool(ga["success"]),
                "n_completed": int(ga["n_completed"]), "K": len(subtasks),
                "m": float(ga["m"]), "b": float(ga["b"]), "l": float(ga["l"]),
                "seed": int(ga["seed"]), "instruction": _s(ga["instruction"]),
                "subtasks": subtasks,
            })
        rel = os.path.abspath(path)
        try:
            rel = os.path.relpath(rel, index_dir)
        except ValueError:  # pragma: no cover - different drive
            pass
        return {
            "path": rel.replace(os.sep, "/"), "kind": kind, "sha256": file_sha256(path),
            "size_bytes": os.path.getsize(path), "config_id": int(a["config_id"]),
            "m": None if dyn is None else float(dyn["m"]), "dynamics": dyn,
            "params_hash": _s(a["params_hash"]), "render_size": int(a["render_size"]),
            "frame_stride": int(a["frame_stride"]), "episodes": len(eps),
            "steps": int(sum(e["length"] for e in eps)),
            "frames": int(sum(e["frames"] for e in eps)), "episode_list": eps,
        }


def build_index(paths: Iterable[str], out_path: str) -> Dict[str, Any]:
    """Validate ``paths`` and write the JSON index to ``out_path`` (atomically)."""
    out_path = os.fspath(out_path)
    index_dir = os.path.dirname(os.path.abspath(out_path))
    files = [_describe(os.fspath(p), index_dir) for p in paths]
    if not files:
        raise ValueError("build_index: no dataset files given")
    files.sort(key=lambda e: (schema.KINDS.index(e["kind"]), e["config_id"], e["path"]))
    seen: Dict[int, str] = {}
    for e in files:
        if e["kind"] == "train":
            if e["config_id"] in seen:
                raise ValueError(f"two train files for config_id {e['config_id']}: "
                                 f"{seen[e['config_id']]} and {e['path']}")
            seen[e["config_id"]] = e["path"]
    index = {
        "index_version": INDEX_VERSION, "schema_version": schema.SCHEMA_VERSION,
        "files": files,
        "totals": {"files": len(files), "episodes": sum(e["episodes"] for e in files),
                   "steps": sum(e["steps"] for e in files),
                   "frames": sum(e["frames"] for e in files)},
    }
    os.makedirs(index_dir, exist_ok=True)
    tmp = f"{out_path}.{os.getpid()}.tmp"
    try:
        with open(tmp, "w", encoding="utf-8") as fh:
            json.dump(index, fh, indent=1, sort_keys=True)
            fh.write("\n")
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, out_path)
    except BaseException:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise
    return index


@dataclass(frozen=True)
class EpisodeRef:
    """One episode as listed in the index (metadata only; ``load`` reads the arrays)."""
    path: str  # absolute path of the HDF5 file
    key: str
    kind: str
    config_id: int
    task_id: int
    length: int
    frames: int
    success: bool
    n_completed: int
    K: int
    m: float
    b: float
    l: float
    seed: int
    instruction: str
    subtasks: tuple
    _index: Any = None

    def load(self, fields: Optional[Sequence[str]] = None) -> Dict[str, Any]:
        """Arrays of this episode (``schema.read_episode``; ``"frames"`` reads obs/frames)."""
        if self._index is not None:
            return self._index.load(self, fields)
        with h5py.File(self.path, "r") as f:
            return schema.read_episode(f["data"][self.key], fields)


class DatasetIndex:
    """Loader for an index written by ``build_index``.  ``verify=True`` re-hashes files."""

    def __init__(self, index_path: str, verify: bool = False):
        self.index_path = os.path.abspath(os.fspath(index_path))
        self.root = os.path.dirname(self.index_path)
        with open(self.index_path, encoding="utf-8") as fh:
            self.data = json.load(fh)
        if self.data.get("index_version") != INDEX_VERSION:
            raise ValueError(f"{index_path}: index_version {self.data.get('index_version')} "
                             f"!= {INDEX_VERSION}")
        self.files: List[Dict[str, Any]] = self.data["files"]
        self._handles: Dict[str, h5py.File] = {}
        if verify:
            for e in self.files:
                p = self.file_path(e)
                got = file_sha256(p)
                if got != e["sha256"]:
                    raise schema.SchemaError(f"{p}: sha256 {got} != index {e['sha256']}")

    # -- files
    def file_path(self, entry: Dict[str, Any]) -> str:
        p = entry["path"]
        return p if os.path.isabs(p) else os.path.normpath(os.path.join(self.root, p))

    def files_of(self, kind: str) -> List[Dict[str, Any]]:
        return [e for e in self.files if e["kind"] == kind]

    @property
    def config_ids(self) -> List[int]:
        return [e["config_id"] for e in self.files_of("train")]

    # -- episodes
    def episodes(self, kind: Optional[str] = "train", config_ids: Optional[Iterable[int]] = None,
                 task_ids: Optional[Iterable[int]] = None, success_only: bool = False
                 ) -> Iterator[EpisodeRef]:
        """Episodes filtered by kind (None = all kinds), config id, task id, success."""
        cids = None if config_ids is None else set(int(c) for c in config_ids)
        tids = None if task_ids is None else set(int(t) for t in task_ids)
        for e in self.files:
            if kind is not None and e["kind"] != kind:
                continue
            if cids is not None and e["config_id"] not in cids:
                continue
            p = self.file_path(e)
            for ep in e["episode_list"]:
                if tids is not None and ep["task_id"] not in tids:
                    continue
                if success_only and not ep["success"]:
                    continue
                yield EpisodeRef(path=p, key=ep["key"], kind=e["kind"],
                                 config_id=e["config_id"], task_id=ep["task_id"],
                                 length=ep["length"], frames=ep["frames"],
                                 success=ep["success"], n_completed=ep["n_completed"],
                                 K=ep["K"], m=ep["m"], b=ep["b"], l=ep["l"], seed=ep["seed"],
                                 instruction=ep["instruction"],
                                 subtasks=tuple(ep["subtasks"]), _index=self)

    def __iter__(self) -> Iterator[EpisodeRef]:
        """TRAIN episodes only (see module docstring)."""
        return self.episodes(kind="train")

    def __len__(self) -> int:
        return sum(e["episodes"] for e in self.files_of("train"))

    def load(self, ref: EpisodeRef, fields: Optional[Sequence[str]] = None) -> Dict[str, Any]:
        f = self._handles.get(ref.path)
        if f is None:
            f = self._handles[ref.path] = h5py.File(ref.path, "r")
        return schema.read_episode(f["data"][ref.key], fields)

    def close(self) -> None:
        for f in self._handles.values():
            try:
                f.close()
            except Exception:  # pragma: no cover
                pass
        self._handles.clear()

    def __enter__(self) -> "DatasetIndex":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def __del__(self) -> None:  # pragma: no cover
        try:
            self.close()
        except Exception:
            pass
