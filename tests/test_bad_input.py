"""Bad input, clear word: a bad params file, a truncated / foreign /
non-HDF5 file given to a stage, an empty instruction, an empty or 1-frame video and a missing
model each exit 2 with a message naming what is wrong -- no traceback, nothing written."""
from __future__ import annotations

import h5py
import numpy as np
import pytest
import yaml

from conftest import ROOT
from onis.cli import main

PARAMS = str(ROOT / "params.yaml")


@pytest.fixture(autouse=True)
def _quiet(monkeypatch):
    monkeypatch.setenv("ONIS_MLFLOW", "0")
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")


def _run(argv, capsys):
    rc = main(argv)
    err = capsys.readouterr().err
    return rc, err


def _bad_files(tmp_path):
    not_h5 = tmp_path / "notes.h5"
    not_h5.write_text("these are not the frames you are looking for")
    foreign = tmp_path / "foreign.h5"
    with h5py.File(foreign, "w") as f:
        f["weights"] = np.arange(4)
    good = tmp_path / "good.h5"
    with h5py.File(good, "w") as f:
        f.attrs["schema_version"] = 1
        f.create_dataset("padding", data=np.zeros(50_000))
    truncated = tmp_path / "truncated.h5"
    truncated.write_bytes(good.read_bytes()[:4000])
    return {"not HDF5": (not_h5, "not an HDF5 file"), "foreign": (foreign, "no onis layout"),
            "truncated": (truncated, "truncated or damaged")}


@pytest.mark.parametrize("case", ["not HDF5", "foreign", "truncated"])
def test_a_bad_hdf5_input_stops_the_stage_naming_the_file(tmp_path, capsys, case):
    path, why = _bad_files(tmp_path)[case]
    out = tmp_path / "emb.h5"
    rc, err = _run(["embed-frames", "--params", PARAMS, "--profile", "tiny", "--backbone", str(tmp_path / "bb.json"),
                    "--data", str(path), "--out", str(out)], capsys)
    assert rc == 2 and str(path) in err and why in err
    assert "Traceback" not in err and not out.exists() and not list(tmp_path.glob("emb.h5*"))


def test_an_output_path_is_not_checked_as_an_input(tmp_path, capsys):
    """A stale (even broken) file under an output's name is the stage's to replace."""
    from onis.cli import check_input_files
    from argparse import Namespace

    stale = tmp_path / "emb.h5"
    stale.write_text("half-written by a killed run")
    check_input_files(Namespace(out=str(stale), data=None))
    with pytest.raises(Exception, match="not an HDF5 file"):
        check_input_files(Namespace(out=None, data=str(stale)))


def test_a_bad_params_file_prints_the_message_without_a_traceback(tmp_path, capsys):
    raw = yaml.safe_load(open(PARAMS))
    raw["evaluation"]["K"] = [0]
    bad = tmp_path / "params.yaml"
    bad.write_text(yaml.safe_dump(raw))
    rc, err = _run(["config", "--params", str(bad)], capsys)
    assert rc == 2 and "evaluation.K" in err and "Traceback" not in err


def test_a_missing_model_exits_2_with_the_cure(tmp_path, capsys):
    rc, err = _run(["imitate", "--params", PARAMS, "--profile", "tiny", "--models", str(tmp_path / "none"),
                    "--instruction", "slide the puck", "--out", str(tmp_path / "r.mp4")], capsys)
    assert rc == 2 and "not found" in err and "snakemake" in err and "Traceback" not in err
    assert not (tmp_path / "r.mp4").exists()


def test_an_empty_instruction_or_a_one_frame_video_is_refused(tmp_path):
    from onis.config import load_config
    from onis.evaluate.imitate import imitate, read_video
    from onis.utils.errors import BadInput

    cfg = load_config(PARAMS, profile="tiny")
    with pytest.raises(BadInput, match="empty instruction"):
        imitate(cfg, None, instruction="   ", out=str(tmp_path / "r.mp4"))
    one = tmp_path / "one.npy"
    np.save(one, np.zeros((1, 16, 16, 3), np.uint8))
    with pytest.raises(BadInput, match="1 frame"):
        read_video(str(one))
    empty = tmp_path / "empty.npy"
    np.save(empty, np.zeros((0, 16, 16, 3), np.uint8))
    with pytest.raises(BadInput, match="expected frames"):
        read_video(str(empty))
    assert not (tmp_path / "r.mp4").exists()
