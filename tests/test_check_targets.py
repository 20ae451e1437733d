"""tools/check_targets.py: the issues' targets read from a metrics.json and from a run's job records."""
from __future__ import annotations

import copy
import json
import sys

import pytest

from conftest import ROOT

sys.path.insert(0, str(ROOT / "tools"))
import check_targets as ct  # noqa: E402

VIDEO = ("BC-Z", "V-DT", "V-SPiRL")
LANGUAGE = ("BC-Z", "L-DT", "Multi-DT", "L-SPiRL")


def _cells(k1: float, k4: float) -> dict:
    return {f"K{K}": {lv: v for lv in ct.LEVELS} for K, v in ((1, k1), (2, (k1 + k4) / 2), (4, k4))}


def _metrics() -> dict:
    """A metrics.json that meets every target."""
    one = {"S-OnIS": {m: _cells(100, 80) for m in ct.MODALITIES}, "U-OnIS": {m: _cells(95, 60) for m in ct.MODALITIES},
           "S-OnIS w/ VQ": {m: _cells(100, 80) for m in ct.MODALITIES}}
    for mod, methods in (("video", VIDEO), ("language", LANGUAGE)):
        for b in methods:
            one.setdefault(b, {})[mod] = _cells(ct.BASELINE_K1[(b, mod)], 40)
    lh = {f"{mod} | K = {K}": {"percent": v} for mod, by_k in
          (("true_skills", {1: 96, 4: 85}), ("language", {1: 92, 4: 65, 10: 25}), ("video", {1: 91, 4: 61, 10: 0}))
          for K, v in by_k.items()}
    return {"interval_method": "two-level bootstrap", "oneshot": one,
            "intervals": {"oneshot": {"S-OnIS": {"video": {"K1": {"stationary": [90.0, 100.0]}}}}},
            "seeds": {m: 3 for m in ct.MAIN_METHODS},
            "episodes": {"oneshot": {m: {mod: 576 for mod in mods} for m, mods in one.items()}},
            "skills": {"U-OnIS": {m: {"val": {"sequence_match": 85.0}} for m in ct.MODALITIES}},
            "ablations": {"long_horizon": {"cells": lh}},
            "provenance": {"jobs": 10, "current": 10, "commits": ["abc"], "stale_code": []}}


def _checks(m: dict) -> list:
    return ct.uonis_checks(m) + ct.baseline_checks(m) + ct.long_horizon_checks(m) + ct.statistics_checks(m)


def _failed(m: dict) -> list[str]:
    return [c.target for c in _checks(m) if c.ok is not True]


def test_results_that_meet_every_target_pass(tmp_path, capsys):
    assert _failed(_metrics()) == []
    p = tmp_path / "metrics.json"
    p.write_text(json.dumps(_metrics()))
    assert ct.main(["--metrics", str(p), "--json", str(tmp_path / "checks.json")]) == 0
    assert "MISSED" not in capsys.readouterr().out
    assert all(c["verdict"] == "met" for c in json.loads((tmp_path / "checks.json").read_text()))


@pytest.mark.parametrize("break_it, missed", [
    (lambda m: m["oneshot"]["L-SPiRL"]["language"]["K1"].update(stationary=79.9), "L-SPiRL language K=1 stationary >= 80"),
    (lambda m: m["oneshot"]["V-SPiRL"]["video"]["K4"].update(high=58.0), "K=1 >= K=4 for every baseline"),
    (lambda m: m["oneshot"]["U-OnIS"]["video"]["K2"].update(low=10.0), "S-OnIS >= U-OnIS > best baseline in every row"),
    (lambda m: m["intervals"]["oneshot"]["S-OnIS"]["video"]["K1"].update(stationary=[0.0, 0.0]), "no zero-wide interval"),
    (lambda m: m["seeds"].update({"V-DT": 1}), "seeds >= 3 for every main method"),
    (lambda m: m["episodes"]["oneshot"]["BC-Z"].update(video=288), ">= 576 episodes per method and modality"),
    (lambda m: m["oneshot"].pop("S-OnIS w/ VQ"), "S-OnIS w/ VQ column in Tables 1/2"),
    (lambda m: m["provenance"].update(stale_code=["train_bcz"]), "every artifact made by the current code"),
    (lambda m: m["ablations"]["long_horizon"]["cells"]["true_skills | K = 4"].update(percent=79.0), "ceiling K=4 >= 80"),
    (lambda m: m["skills"]["U-OnIS"]["language"]["val"].update(sequence_match=50.0),
     "U-OnIS language validation sequence match >= 80"),
])
def test_a_missed_target_is_reported(break_it, missed, tmp_path):
    m = copy.deepcopy(_metrics())
    break_it(m)
    assert _failed(m) == [missed]
    p = tmp_path / "metrics.json"
    p.write_text(json.dumps(m))
    assert ct.main(["--metrics", str(p)]) == 1


def test_an_absent_number_is_not_measured_rather_than_met():
    m = _metrics()
    del m["ablations"]
    lh = [c for c in ct.long_horizon_checks(m)]
    assert {c.ok for c in lh[:-1]} == {None} and lh[-1].ok is False   # "video K=10 reported"


def test_stage_budget_is_the_larger_of_half_the_job_time_and_the_critical_path():
    from onis.pipeline import Pipeline

    pipe = Pipeline.from_params(str(ROOT / "params.yaml"), profile="quick")
    minutes = {"train_u_onis": 10, "label_skills_u_onis": 5, "train_skill_decoder_u_onis": 3,
               "train_transfer_u_onis": 4, "evaluate_u_onis_video": 6, "evaluate_u_onis_language": 7}
    recs, t = [], 0.0
    for rule, m in minutes.items():
        recs.append({"rule": rule, "starttime": t, "endtime": t + 60 * m})
        t += 60 * m
    total, crit, est = ct.stage_budget(recs, list(minutes), pipe)
    assert total == pytest.approx(35)
    # train -> label -> the transfer (4 > the decoder's 3) -> the language evaluation (7)
    assert crit == pytest.approx(10 + 5 + 4 + 7) and est == pytest.approx(26)


def test_headline_cells_carry_mean_interval_seeds_range_and_paper():
    m = _metrics()
    m["paper"] = {"oneshot": {"S-OnIS": {"video": {"K1": {"stationary": 100.0}}}}}
    spread = {"cells": [{"specs": "oneshot", "method": "S-OnIS", "modality": "video", "K": 1, "level": "stationary",
                         "min": 0.958, "max": 1.0}]}
    rows = ct.headline(m, spread).splitlines()
    assert "| S-OnIS | video | 1 | stationary | 100.0 [90.0, 100.0] | 3 | 95.8-100.0 | 100.0 |" in rows
    # every method x modality it has x K 1 / 4 x stationary / high, plus the two header lines
    n = sum(len(mods) for mods in m["oneshot"].values())
    assert len(rows) == 2 + 4 * n
