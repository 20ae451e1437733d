"""Language instructions for multi-stage Meta-world.

Three kinds of text live here:

* **Subtask-level instructions** (``subtask_instruction``): the canonical phrase of a subtask
  is its name in ``onis.envs.SUBTASKS`` ("slide puck", "close drawer", "push button",
  "open door", "close box", "press handle", "pull lever", "insert stick", plus the
  long-horizon subtasks the env defines).  These are what the *annotated* subset stores per
  step (``subtask_instructions``); only S-OnIS prompt learning may read them.
* **Episode-level instructions** (``episode_instruction``): the subtask phrases of a task in
  execution order joined by ``", then "``, e.g.
  ``"slide puck, then close drawer, then push button, then open door"``.  Every episode of
  every dataset file carries one (root of ``demo_i`` attrs, ``instruction``).
* **Held-out rephrasings** (``REPHRASINGS``): the paper's instruction-variation evaluation
  (Table "Examples of instruction variations", App. C): ``verb_replacement``,
  ``modifier_extension``, ``verbose_instruction``.  The entries for the four main subtasks
  are copied verbatim from the paper's table; the entries for the other subtasks follow the
  same pattern and are ours.  Training data never uses them (``tests/test_instructions.py``
  checks disjointness), and the ``domain`` CLIP corpus must exclude ``heldout_phrases()``.

``parse_instruction(text)`` maps an instruction back to its subtask names.  It lower-cases,
drops articles ("the", "a", "an") and separators ("then", "and", "after", "that", "finally",
",", ".", ";"), then greedily matches the longest known phrase.  By default only canonical
phrases are accepted; ``allow_variants=True`` also accepts the held-out variants (for
evaluating the instruction-variation table).  An unknown word raises
``UnknownInstructionError`` naming the word.
"""
from __future__ import annotations

import re
from typing import Dict, Iterable, List, Optional, Sequence, Tuple

from onis.constants import INSTRUCTION_VARIANTS
from onis.utils.errors import BadInput

__all__ = [
    "BASE_SUBTASK_INSTRUCTIONS",
    "REPHRASINGS",
    "REPHRASING_NAMES",
    "EPISODE_SEPARATOR",
    "UnknownInstructionError",
    "known_subtasks",
    "subtask_instruction",
    "episode_instruction",
    "variant_instruction",
    "training_instructions",
    "heldout_phrases",
    "parse_instruction",
    "split_clauses",
]

EPISODE_SEPARATOR = ", then "

# Canonical subtask-level instruction = the subtask name (the env's SUBTASKS keys).
BASE_SUBTASK_INSTRUCTIONS: Dict[str, str] = {
    "slide puck": "slide puck",
    "close drawer": "close drawer",
    "push button": "push button",
    "open door": "open door",
    "close box": "close box",
    "press handle": "press handle",
    "pull lever": "pull lever",
    "insert stick": "insert stick",
}

# Held-out instruction rephrasings (the paper's instruction variants).  First four entries of each set: verbatim from the paper.
REPHRASINGS: Dict[str, Dict[str, str]] = {
    "verb_replacement": {
        "push button": "press the button",
        "open door": "pull the door",
        "close drawer": "shut the drawer",
        "slide puck": "move the puck",
        # ours, same pattern
        "close box": "shut the box",
        "press handle": "push down the handle",
        "pull lever": "raise the lever",
        "insert stick": "put in the stick",
    },
    "modifier_extension": {
        "push button": "push the red button",
        "open door": "open the black door",
        "close drawer": "close the green drawer",
        "slide puck": "slide the black puck",
        # ours
        "close box": "close the brown box",
        "press handle": "press the red handle",
        "pull lever": "pull the red lever",
        "insert stick": "insert the blue stick",
    },
    "verbose_instruction": {
        "push button": "press the red button on yellow box",
        "open door": "open the closed black door on the desk",
        "close drawer": "close the green drawer on the desk",
        "slide puck": "move the black plate to the white goal on the left side",
        # ours
        "close box": "put the lid on the brown box on the desk",
        "press handle": "press down the red handle on the desk",
        "pull lever": "pull up the red lever on the right side",
        "insert stick": "push the blue stick into the hole on the desk",
    },
}
REPHRASING_NAMES: Tuple[str, ...] = tuple(REPHRASINGS)
assert REPHRASING_NAMES == INSTRUCTION_VARIANTS, "onis.constants.INSTRUCTION_VARIANTS names the sets of REPHRASINGS"

_STOPWORDS = frozenset({"the", "a", "an"})
_SEPARATORS = frozenset({"then", "and", "after", "that", "finally", "next", ",", ".", ";"})
_TOKEN_RE = re.compile(r"[a-z0-9_\-]+|[,.;]")


class UnknownInstructionError(BadInput):
    """An instruction contains a word or phrase that names no known subtask."""


def known_subtasks() -> List[str]:
    """All subtask names: the built-in ones plus every name in ``onis.envs.SUBTASKS``
    (long-horizon subtasks included) when the env package is importable."""
    names = list(BASE_SUBTASK_INSTRUCTIONS)
    try:  # the env package may not exist yet (or may fail to import without MuJoCo)
        from onis.envs import SUBTASKS  # type: ignore

        for n in SUBTASKS:
            if n not in names:
                names.append(str(n))
    except Exception:  # pragma: no cover - depends on env availability
        pass
    return names


def subtask_instruction(name: str) -> str:
    """Canonical subtask-level instruction of subtask ``name`` (its normalized name)."""
    if name in BASE_SUBTASK_INSTRUCTIONS:
        return BASE_SUBTASK_INSTRUCTIONS[name]
    norm = " ".join(str(name).replace("_", " ").replace("-", " ").lower().split())
    if not norm:
        raise UnknownInstructionError(f"empty subtask name {name!r}")
    return norm


def episode_instruction(subtasks: Sequence[str]) -> str:
    """Episode-level instruction: subtask phrases in order joined by ', then '."""
    if len(subtasks) == 0:
        raise ValueError("episode_instruction needs at least one subtask")
    return EPISODE_SEPARATOR.join(subtask_instruction(s) for s in subtasks)


def variant_instruction(subtasks: Sequence[str], variant: str) -> str:
    """Episode-level instruction built from a held-out variant set (evaluation only)."""
    if variant not in REPHRASINGS:
        raise KeyError(f"unknown instruction variant {variant!r}; known: {list(REPHRASINGS)}")
    table = REPHRASINGS[variant]
    missing = [s for s in subtasks if s not in table]
    if missing:
        raise KeyError(f"variant {variant!r} has no phrase for subtask(s) {missing}")
    return EPISODE_SEPARATOR.join(table[s] for s in subtasks)


def training_instructions(tasks: Optional[Iterable[Sequence[str]]] = None) -> List[str]:
    """Every instruction string the datasets may contain: all subtask-level phrases and the
    episode-level instruction of each task in ``tasks`` (default: ``onis.envs.TASKS``)."""
    out = [subtask_instruction(s) for s in known_subtasks()]
    if tasks is None:
        try:
            from onis.envs import TASKS  # type: ignore

            tasks = TASKS
        except Exception:  # pragma: no cover
            import itertools

            tasks = list(itertools.permutations(
                ("slide puck", "close drawer", "push button", "open door")))
    out.extend(episode_instruction(t) for t in tasks)
    return out


def heldout_phrases() -> List[str]:
    """All held-out variant phrases (must never appear in any training text/corpus)."""
    return sorted({p for table in REPHRASINGS.values() for p in table.values()})


def _tokens(text: str) -> List[str]:
    return _TOKEN_RE.findall(text.lower().replace("_", " "))


def _content(tokens: Iterable[str]) -> Tuple[str, ...]:
    return tuple(t for t in tokens if t not in _STOPWORDS and t not in _SEPARATORS)


def _phrase_table(allow_variants: bool, subtasks: Optional[Sequence[str]]
                  ) -> Dict[Tuple[str, ...], str]:
    names = list(subtasks) if subtasks is not None else known_subtasks()
    table: Dict[Tuple[str, ...], str] = {}
    for n in names:
        table[_content(_tokens(subtask_instruction(n)))] = n
    if allow_variants:
        for vt in REPHRASINGS.values():
            for n, phrase in vt.items():
                if n in names:
                    key = _content(_tokens(phrase))
                    prev = table.get(key)
                    if prev is not None and prev != n:  # pragma: no cover - table bug
                        raise AssertionError(f"ambiguous phrase {phrase!r}: {prev} / {n}")
                    table[key] = n
    return table


_CLAUSE_SEP_RE = re.compile(
    r"\s*(?:[,;.]|\bafter that\b|\bafterwards\b|\band then\b|\bthen\b|\band\b|\bfinally\b|\bnext\b)\s*")


def split_clauses(text: str) -> List[str]:
    """Split an episode-level instruction into its clauses by SEPARATORS only (commas,
    semicolons, full stops, "then", "and", "after that", "afterwards", "finally", "next"): no
    subtask name, verb or noun is looked up, so any wording survives (this is the S-OnIS
    language path; the clauses go to the CLIP text tower).

    >>> split_clauses("Press the button, then shut the drawer and finally open the door.")
    ['press the button', 'shut the drawer', 'open the door']
    """
    if not isinstance(text, str):
        raise TypeError(f"instruction must be str, got {type(text).__name__}")
    parts = [" ".join(p.split()) for p in _CLAUSE_SEP_RE.split(text.lower())]
    parts = [p for p in parts if p]
    if not parts:
        raise UnknownInstructionError(f"instruction {text!r} has no clause")
    return parts


def parse_instruction(text: str, allow_variants: bool = False,
                      subtasks: Optional[Sequence[str]] = None) -> List[str]:
    """Parse an (episode- or subtask-level) instruction into subtask names, in order.

    >>> parse_instruction("slide the puck, then open the door")
    ['slide puck', 'open door']

    Raises ``UnknownInstructionError`` naming the first unknown word, or the unmatched
    phrase when every word is known but they form no subtask (e.g. "slide door").
    """
    if not isinstance(text, str):
        raise TypeError(f"instruction must be str, got {type(text).__name__}")
    table = _phrase_table(allow_variants, subtasks)
    vocab = {w for key in table for w in key}
    words = _content(_tokens(text))
    if not words:
        raise UnknownInstructionError(f"instruction {text!r} names no subtask")
    unknown = [w for w in words if w not in vocab]
    if unknown:
        raise UnknownInstructionError(
            f"unknown word {unknown[0]!r} in instruction {text!r}"
            + ("" if allow_variants else " (held-out variants are not accepted "
               "unless allow_variants=True)"))
    maxlen = max(len(k) for k in table)
    out: List[str] = []
    i = 0
    while i < len(words):
        for L in range(min(maxlen, len(words) - i), 0, -1):
            name = table.get(words[i:i + L])
            if name is not None:
                out.append(name)
                i += L
                break
        else:
            raise UnknownInstructionError(
                f"no subtask matches {' '.join(words[i:i + 3])!r}... in instruction {text!r}; "
                f"known subtasks: {sorted(set(table.values()))}")
    return out
