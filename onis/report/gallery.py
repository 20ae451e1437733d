"""The report's rollout gallery: the GIFs of stage ``rollout_gallery``
(:mod:`onis.evaluate.gallery`, manifest ``paper_figures/gallery.json``) with their episodes."""
from __future__ import annotations

import json
import os


def gallery_markdown(manifest: str, rel_to: str) -> str:
    """The report's gallery section: the GIFs with their episodes."""
    with open(manifest) as f:
        eps = json.load(f)["episodes"]
    if not eps:
        return ""
    out = ["## Rollout gallery (S-OnIS, video demonstrations)", "",
           "The first success and the first failure of each K in Table 1's S-OnIS run, replayed alone (same "
           "demonstration, seed and dynamics) and filmed; a caption gives the replay's outcome "
           "(subtasks completed / K) and the table's.", ""]
    for e in eps:
        rel = os.path.relpath(e["gif"], rel_to)
        out.append(f"**K = {e['K']}, {e['level']}, task {e['task_id']} ({', '.join(e['subtasks'])}), "
                   f"m = {e['m']:.2f}, b = {e['b']:.2f}**: replay {'success' if e['success'] else 'failure'} "
                   f"({e['completed']}/{e['K']}; table: {e['table_completed']}/{e['K']})  ")
        out.append(f"![{os.path.basename(rel)}]({rel})")
        out.append("")
    return "\n".join(out) + "\n"
