"""Dataset statistics from the index (no HDF5 reads).

``dataset_stats(index_path)`` returns::

    {"configs": [{"config_id", "m", "episodes", "steps", "frames",
                  "expert_success", "full_success"}, ...],   # train files, by config_id
     "annotated":  {"files", "episodes", "steps", "frames", "expert_success", "full_success",
                    "config_ids", "task_ids"} or None,
     "eval_demos": {... same ..., "task_ids"} or None,
     "total":      {"files", "episodes", "steps", "frames", "expert_success", "full_success"}}

``expert_success`` = mean over episodes of (subtasks completed in order) / K — the paper's
success rate; ``full_success`` = fraction of episodes with all K subtasks done.
``format_stats(stats)`` renders a markdown table.
"""
from __future__ import annotations

from typing import Any, Dict, List, Optional

from .index import DatasetIndex

__all__ = ["dataset_stats", "format_stats"]


def _summ(eps: List[Dict[str, Any]]) -> Dict[str, Any]:
    n = len(eps)
    return {
        "episodes": n,
        "steps": int(sum(e["length"] for e in eps)),
        "frames": int(sum(e["frames"] for e in eps)),
        "expert_success": (sum(e["n_completed"] / e["K"] for e in eps) / n) if n else None,
        "full_success": (sum(1.0 for e in eps if e["success"]) / n) if n else None,
    }


def _kind_summary(idx: DatasetIndex, kind: str) -> Optional[Dict[str, Any]]:
    files = idx.files_of(kind)
    if not files:
        return None
    eps = [ep for f in files for ep in f["episode_list"]]
    out = {"files": len(files), **_summ(eps),
           "task_ids": sorted({ep["task_id"] for ep in eps}),
           "m_values": sorted({round(ep["m"], 6) for ep in eps})}
    return out


def dataset_stats(index_path: str) -> Dict[str, Any]:
    idx = DatasetIndex(index_path)
    configs = []
    for f in sorted(idx.files_of("train"), key=lambda e: e["config_id"]):
        configs.append({"config_id": f["config_id"], "m": f["m"], **_summ(f["episode_list"])})
    all_eps = [ep for f in idx.files for ep in f["episode_list"]]
    return {
        "configs": configs,
        "annotated": _kind_summary(idx, "annotated"),
        "eval_demos": _kind_summary(idx, "eval_demos"),
        "total": {"files": len(idx.files), **_summ(all_eps)},
    }


def _pct(x: Optional[float]) -> str:
    return "-" if x is None else f"{100 * x:.1f}%"


def format_stats(stats: Dict[str, Any]) -> str:
    """Markdown table of ``dataset_stats`` output."""
    lines = ["| set | m | episodes | steps | frames | expert success | full success |",
             "|---|---|---|---|---|---|---|"]
    for c in stats["configs"]:
        lines.append(f"| config {c['config_id']} | {c['m']:+.2f} | {c['episodes']} | "
                     f"{c['steps']} | {c['frames']} | {_pct(c['expert_success'])} | "
                     f"{_pct(c['full_success'])} |")
    for name in ("annotated", "eval_demos"):
        s = stats.get(name)
        if s:
            lines.append(f"| {name} | mixed | {s['episodes']} | {s['steps']} | {s['frames']} | "
                         f"{_pct(s['expert_success'])} | {_pct(s['full_success'])} |")
    t = stats["total"]
    lines.append(f"| **total** | | {t['episodes']} | {t['steps']} | {t['frames']} | "
                 f"{_pct(t['expert_success'])} | {_pct(t['full_success'])} |")
    return "\n".join(lines) + "\n"
