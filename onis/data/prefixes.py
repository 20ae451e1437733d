"""k-subtask prefixes of the train episodes (ours): training that covers what evaluation asks.

Evaluation gives a method the demonstration of a K-subtask task (K = 1, 2, 4): a one-clause
instruction, or a video cut after the K-th subtask.  The train episodes are four-subtask
episodes; their k-subtask prefixes (k < 4) are the episodes of the k-subtask tasks, cut where
the environment's per-subtask reward says subtask k was done (``skill_boundaries``: the step
whose action completed each subtask, the reward every method has in the data -- DT reads it as
its return), paired with the instruction's first k clauses (split by separators only).  A
method that reads them sees when a subtask was rewarded, never which subtask a step belongs to
or a subtask-level instruction of the data.
"""
from __future__ import annotations

from onis.data.instructions import EPISODE_SEPARATOR, split_clauses


def instruction_prefix(instruction: str, k: int) -> str:
    """The instruction of the first k subtasks: its first k clauses (split by separators only)
    joined as an episode-level instruction (``episode_instruction`` of the task's k-prefix)."""
    return EPISODE_SEPARATOR.join(split_clauses(instruction)[:k])


def episode_views(length: int, boundaries, n_subtasks: int, prefixes: bool) -> list[tuple[int, int]]:
    """(k, end) of the views of one train episode: the episode itself (its K-subtask
    instruction, steps 0 .. T-1) and, with ``prefixes``, every k-subtask prefix it completed
    (k < K): steps 0 .. b_k, where b_k is the step whose action completed subtask k -- the
    environment's per-subtask reward, which every method has in the data -- paired with the
    instruction's first k clauses (ours)."""
    views = [(int(n_subtasks), int(length))]
    if prefixes:
        views += [(k, int(boundaries[k - 1]) + 1) for k in range(1, min(len(boundaries), n_subtasks - 1) + 1)]
    return views
