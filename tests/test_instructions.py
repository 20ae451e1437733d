import itertools

import pytest

from onis.data import instructions as ins
from onis.data.instructions import (REPHRASINGS, UnknownInstructionError, episode_instruction,
                                    parse_instruction, subtask_instruction, variant_instruction)

MAIN = ("slide puck", "close drawer", "push button", "open door")
OTHER = ("close box", "press handle", "pull lever", "insert stick")
TASKS = list(itertools.permutations(MAIN))


def test_episode_instruction_format():
    assert episode_instruction(MAIN) == \
        "slide puck, then close drawer, then push button, then open door"
    assert episode_instruction(["open door"]) == "open door"
    with pytest.raises(ValueError):
        episode_instruction([])


@pytest.mark.parametrize("task", TASKS + [OTHER, MAIN + OTHER, ("pull lever",)])
def test_roundtrip(task):
    assert parse_instruction(episode_instruction(task)) == list(task)


def test_parse_tolerates_articles_and_separators():
    assert parse_instruction("slide the puck, then open the door") == ["slide puck", "open door"]
    assert parse_instruction("Push button and then close the drawer.") == \
        ["push button", "close drawer"]
    assert parse_instruction("pull lever, open door and close the box") == \
        ["pull lever", "open door", "close box"]


def test_parse_rejects_unknown_word():
    with pytest.raises(UnknownInstructionError, match="unknown word 'fridge'"):
        parse_instruction("slide puck, then open the fridge")
    with pytest.raises(UnknownInstructionError, match="no subtask matches 'slide door'"):
        parse_instruction("slide door")
    with pytest.raises(UnknownInstructionError, match="names no subtask"):
        parse_instruction("then, and")
    # held-out variants are unknown to the default (training) parser
    with pytest.raises(UnknownInstructionError, match="unknown word 'shut'"):
        parse_instruction("shut the drawer")


def test_variants_tables_match_paper():
    assert set(REPHRASINGS) == {"verb_replacement", "modifier_extension", "verbose_instruction"}
    assert REPHRASINGS["verb_replacement"]["push button"] == "press the button"
    assert REPHRASINGS["modifier_extension"]["open door"] == "open the black door"
    assert REPHRASINGS["verbose_instruction"]["slide puck"] == \
        "move the black plate to the white goal on the left side"
    for table in REPHRASINGS.values():
        assert set(MAIN + OTHER) <= set(table)


@pytest.mark.parametrize("variant", list(REPHRASINGS))
def test_variants_parse_with_allow_variants(variant):
    for task in TASKS[:6] + [OTHER]:
        text = variant_instruction(task, variant)
        assert parse_instruction(text, allow_variants=True) == list(task)


def test_variants_disjoint_from_training():
    train = ins.training_instructions(TASKS + [OTHER])
    train_set = set(train)
    for name, table in REPHRASINGS.items():
        for sub, phrase in table.items():
            assert phrase not in train_set, (name, phrase)
            assert phrase != subtask_instruction(sub)
            # nor embedded as a whole phrase in any training instruction
            assert not any(phrase in t for t in train), (name, phrase)
        for task in TASKS:
            assert variant_instruction(task, name) not in train_set
    # distinct across variant sets for a given subtask where the paper differs
    assert set(ins.heldout_phrases()).isdisjoint(train_set)


def test_unknown_variant():
    with pytest.raises(KeyError):
        variant_instruction(MAIN, "nope")
