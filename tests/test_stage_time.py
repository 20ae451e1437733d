"""Where a stage's time goes (onis.utils.timing): the training loop, the rollout selection and
the checkpoint report their parts into the stage's clock; the split is one log line."""
from __future__ import annotations

import time

import pytest
import torch

from onis.train import Selection, fit, save_checkpoint
from onis.utils import timing


def test_the_split_names_setup_updates_validation_saving(tmp_path):
    lin = torch.nn.Linear(4, 1)
    x = torch.randn(32, 4)

    def step(i):
        time.sleep(0.002)
        return lin(x).pow(2).mean(), {}

    def validate(snap):
        time.sleep(0.05)
        return 0.0

    with timing.stage_clock() as clock:
        time.sleep(0.03)                                  # loading data
        sel = Selection((lin,), 20, every=10, validate=validate)
        fit([(lin.parameters(), 1e-3)], step, 20, "t", select=sel, progress=False)
        sel.finish()
        save_checkpoint(str(tmp_path / "m.pt"), {"w": lin.state_dict()})
        split = clock.summary()
    assert split["setup"] >= 0.03
    assert split["validation"] >= 0.1 and split["validation"] == pytest.approx(sel.seconds, abs=1e-3)
    assert split["updates"] >= 20 * 0.002 and split["updates"] < split["validation"]   # the validations not in it
    assert split["saving"] > 0
    parts = sum(v for k, v in split.items() if k != "total")
    assert parts == pytest.approx(split["total"], abs=0.01)
    assert timing.parse_log("x\n2026-01-01 INFO onis: s: " + timing.log_line(split) + "\n") == split


def test_without_a_stage_nothing_is_recorded():
    timing.report("updates", 1.0)          # a library call outside a stage: no clock, no error
    with timing.stage_clock() as c:
        with pytest.raises(ValueError, match="allowed"):
            c.add("lunch", 1.0)
