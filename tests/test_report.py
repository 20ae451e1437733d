"""results/tables.md and figures from (fake) artifacts (onis/report)."""

from __future__ import annotations

import copy
import json
import os

import numpy as np

from conftest import FAKE_STATS, ROOT, write_fake_demos
from onis.config import load_config
from onis.report import write_report
from onis.report.figures import stage_frames

PNG = b"\x89PNG\r\n\x1a\n"


def test_stage_frames_are_at_subtask_boundaries(tmp_path):
    h5 = tmp_path / "eval_demos.h5"
    write_fake_demos(h5, K=4, T=40, stride=4)
    demo, attrs, panels = stage_frames(str(h5))
    assert demo == "demo_0" and attrs["task_id"] == 10
    titles = [t for t, _ in panels]
    assert titles == ["start", "1. slide puck", "2. close drawer", "3. push button", "4. open door"]
    # stage k ends at step 10k+9; nearest rendered steps (stride 4): 8, 20, 28, 36 (ties -> first)
    steps = [int(fr[0, 0, 0]) for _, fr in panels]
    assert steps == [0, 8, 20, 28, 36]


def test_write_report(tmp_path):
    cfg = load_config(ROOT / "params.yaml", profile="tiny")
    h5 = tmp_path / "eval_demos.h5"
    write_fake_demos(h5)
    out = tmp_path / "results" / "tables.md"
    figs = tmp_path / "paper_figures"
    info = write_report(cfg, index_path="results/data/index.json", eval_demos_path=str(h5), out_path=str(out),
                        figures_dir=str(figs), stats=copy.deepcopy(FAKE_STATS))
    text = out.read_text()
    for f in ("multistage_task.png", "expert_success.png"):
        assert (figs / f).read_bytes()[:8] == PNG
        assert f in text
    assert len(info["figures"]) == 2
    # header
    assert "| profile | `tiny` |" in text
    assert "| CLIP backbone | n/a yet |" in text
    assert "| git commit |" in text and "| date |" in text
    assert f"| params hash | `{cfg.hash[:16]}` |" in text
    # dataset table: our numbers from the stats, the paper's only in the paper column
    assert "| config 0 | -0.30 | 16 | 8,000 | 800 | 93.8% | 87.5% | 240 |" in text
    assert "| config 6 | +0.00 | 16 | 7,000 | 700 | 100.0% | 100.0% | 240 |" in text
    assert "| **train total** (2 configs) |  | 32 | 15,000 | 1,500 | 96.9% | 93.8% | 3,120 |" in text
    assert "| annotated | mixed | 4 | 2,000 | 200 | 100.0% | 100.0% | 24 |" in text
    assert "eval demos" not in text  # None in the stats: no row
    header = [ln for ln in text.splitlines() if ln.startswith("| set |")][0]
    assert header.split("|")[-2].strip() == "paper episodes"
    # no temp files left behind
    assert not [p for p in tmp_path.rglob("*") if ".tmp-" in p.name]


def test_report_without_demos_and_empty_stats(tmp_path):
    cfg = load_config(ROOT / "params.yaml", profile="tiny")
    out = tmp_path / "tables.md"
    info = write_report(cfg, index_path="idx.json", out_path=str(out), figures_dir=str(tmp_path / "f"),
                        stats={"configs": []})
    assert out.exists() and len(info["figures"]) == 1


def test_atomic_writes(tmp_path):
    import pytest

    from onis.utils.io import atomic_path, atomic_write_json, read_json

    p = tmp_path / "a" / "x.json"
    atomic_write_json(p, {"b": np.int64(3), "a": np.arange(2)})
    assert read_json(p) == {"a": [0, 1], "b": 3}
    with pytest.raises(RuntimeError):
        with atomic_path(p) as tmp:
            open(tmp, "w").write("half")
            raise RuntimeError
    assert read_json(p) == {"a": [0, 1], "b": 3}
    assert sorted(x.name for x in p.parent.iterdir()) == ["x.json"]


def test_seeding_is_stable():
    from onis.utils.seeding import derive_seed, make_rng

    assert derive_seed(0, "generate_data", 3) == derive_seed(0, "generate_data", 3)
    assert derive_seed(0, "generate_data", 3) != derive_seed(0, "generate_data", 4)
    assert make_rng(1, "x").integers(1 << 30) == make_rng(1, "x").integers(1 << 30)


def test_tracking_records_a_run(tmp_path, monkeypatch):
    """MLflow: params (flattened), metrics, tags git_commit/profile/stage, artifacts."""
    from onis import tracking

    monkeypatch.setenv("ONIS_MLFLOW", "1")
    monkeypatch.setenv("ONIS_MLFLOW_FLUSH", "sync")
    monkeypatch.setenv("MLFLOW_TRACKING_URI", f"sqlite:///{tmp_path / 'mlflow.db'}")
    (tmp_path / "params.yaml").write_text((ROOT / "params.yaml").read_text())
    cfg = load_config(tmp_path / "params.yaml", profile="tiny")
    art = tmp_path / "a.txt"
    art.write_text("hi")
    with tracking.run("unit_stage", cfg, tags={"config_id": 3}) as rec:
        rec.log_metrics({"episodes": 16, "note": "x"})
        rec.log_artifact(str(art))
    from mlflow.tracking import MlflowClient

    client = MlflowClient(tracking_uri=f"sqlite:///{tmp_path / 'mlflow.db'}")
    (run,) = client.search_runs([client.get_experiment_by_name("onis").experiment_id])
    assert run.data.tags["stage"] == "unit_stage" and run.data.tags["profile"] == "tiny"
    assert "git_commit" in run.data.tags and run.data.tags["config_id"] == "3"
    assert run.data.params["data.render_size"] == "64"
    assert run.data.metrics == {"episodes": 16.0}
    assert run.info.status == "FINISHED"
    assert [a.path for a in client.list_artifacts(run.info.run_id)] == ["a.txt"]


def _runs(db):
    import sqlite3

    if not db.exists():
        return []
    con = sqlite3.connect(db)
    try:
        return con.execute("select r.status, t.value from runs r join tags t on t.run_uuid = r.run_uuid "
                           "where t.key = 'stage'").fetchall()
    except sqlite3.OperationalError:   # the schema is being created
        return []
    finally:
        con.close()


def test_tracking_spools_and_one_flush_logs_every_run(tmp_path, monkeypatch):
    """ONIS_MLFLOW_FLUSH=defer: a stage only spools its run (artifacts frozen at the stage's end);
    `onis track-flush` logs all of them, and a record it cannot log stays for the next flush."""
    from onis import tracking
    from onis.cli import main

    monkeypatch.setenv("ONIS_MLFLOW", "1")
    monkeypatch.setenv("ONIS_MLFLOW_FLUSH", "defer")
    monkeypatch.delenv("MLFLOW_TRACKING_URI", raising=False)
    monkeypatch.chdir(tmp_path)
    art = tmp_path / "stage.log"
    for i in range(3):
        art.write_text(f"log {i}")
        with tracking.run(f"stage_{i}") as rec:
            rec.log_metric("i", i)
            rec.log_curve("loss", [0, 1, 2], [1.0, 0.5, 0.25])
            rec.log_artifact(str(art))
    art.write_text("changed after the stages")
    assert not (tmp_path / "mlflow.db").exists() and len(tracking.pending(tmp_path)) == 3
    bad = tracking.spool_dir(tmp_path) / "0000000000000-1-bad.json"
    bad.write_text("{not json")
    assert main(["track-flush"]) == 1                      # one record could not be logged: it stays
    assert tracking.pending(tmp_path) == [bad]
    assert sorted(v for _, v in _runs(tmp_path / "mlflow.db")) == ["stage_0", "stage_1", "stage_2"]
    from mlflow.tracking import MlflowClient

    client = MlflowClient(tracking_uri=f"sqlite:///{tmp_path / 'mlflow.db'}")
    runs = client.search_runs([client.get_experiment_by_name("onis").experiment_id], order_by=["tags.stage ASC"])
    r0 = runs[0]
    assert r0.data.metrics["i"] == 0.0 and r0.info.status == "FINISHED"
    assert [m.value for m in client.get_metric_history(r0.info.run_id, "loss")] == [1.0, 0.5, 0.25]
    local = client.download_artifacts(r0.info.run_id, "stage.log", str(tmp_path / "dl"))
    assert open(local).read() == "log 0"                     # the artifact as the stage left it
    bad.unlink()
    assert main(["track-flush"]) == 0 and not list(tracking.spool_dir(tmp_path).glob("*/"))


def test_tracking_background_flush(tmp_path, monkeypatch):
    """ONIS_MLFLOW_FLUSH=detach (the default): the stage returns before its run is logged and a
    background flusher logs it; a flusher finding another one queued leaves the work to it."""
    import fcntl
    import time

    from onis import tracking

    monkeypatch.setenv("ONIS_MLFLOW", "1")
    monkeypatch.delenv("ONIS_MLFLOW_FLUSH", raising=False)
    monkeypatch.delenv("MLFLOW_TRACKING_URI", raising=False)
    monkeypatch.chdir(tmp_path)
    d = tracking.spool_dir(tmp_path)
    d.mkdir(parents=True)
    with open(d / ".queue.lock", "a") as q:        # another flusher is queued: this one returns at once
        fcntl.flock(q, fcntl.LOCK_EX)
        monkeypatch.setenv("ONIS_MLFLOW_FLUSH", "defer")
        with tracking.run("queued"):
            pass
        assert tracking.flush(tmp_path, wait=False) == 0 and len(tracking.pending(tmp_path)) == 1
    monkeypatch.setenv("ONIS_MLFLOW_FLUSH", "detach")
    with tracking.run("background"):
        pass
    deadline = time.time() + 180
    while time.time() < deadline and len(_runs(tmp_path / "mlflow.db")) < 2:
        time.sleep(0.5)
    assert sorted(v for _, v in _runs(tmp_path / "mlflow.db")) == ["background", "queued"]
    while time.time() < deadline and tracking.pending(tmp_path):
        time.sleep(0.2)
    assert not tracking.pending(tmp_path)


def test_tracking_disabled(tmp_path, monkeypatch):
    from onis import tracking

    monkeypatch.setenv("ONIS_MLFLOW", "0")
    monkeypatch.chdir(tmp_path)
    with tracking.run("x") as rec:
        rec.log_metric("a", 1)
    assert not (tmp_path / "mlflow.db").exists()


def test_training_table_and_figure_from_checkpoints(tmp_path):
    """The report's "Training and model selection" section reads each checkpoint's curves:
    pi_tr's logged BC loss and validation history, a baseline's action loss and selection."""
    import torch

    from onis.report.training import write_training

    tr = tmp_path / "transfer_s_onis.pt"
    torch.save({"kind": "transfer", "skill_encoder": "s_onis",
                "history": {"step": [0, 50, 99], "bc": [0.5, 0.1, 0.02], "val_step": [50, 100],
                            "val_score": [0.25, 0.75], "selected_step": 100}}, tr)
    bl = tmp_path / "dt_video.pt"
    torch.save({"kind": "dt", "variant": "dt_video", "curves": {"loss": [1.0] * 19 + [0.3]},
                "selection": {"val_step": [10, 20], "val_score": [0.5, 0.125], "selected_step": 10}}, bl)
    text, figs, _ = write_training([str(tr), str(bl), str(tmp_path / "missing.pt")], str(tmp_path / "figs"))
    rows = {line.split("|")[1].strip(): line for line in text.splitlines() if line.startswith("| ")}
    assert "| 100 | 0.0200 | 50: 0.25, 100: 0.75 | 100 |" in rows["pi_tr (S-OnIS)"]
    assert "| 20 | 0.3000 | 10: 0.50, 20: 0.12 | 10 |" in rows["dt_video"]
    assert figs and (tmp_path / "figs" / "training_curves.png").stat().st_size > 1000


def test_plot_data_files_follow_their_artifacts(tmp_path):
    """onis.report.plots: one CSV per checkpoint / eval artifact, named after it, the numbers
    from the artifact; dvc.yaml's top-level plots name exactly the files the report writes."""
    import csv

    from onis.pipeline import DVC_PLOTS, STAGES
    from onis.report.plots import write_plots

    ev = tmp_path / "eval" / "onis_s_onis_video.json"
    ev.parent.mkdir()
    ev.write_text(json.dumps({"summary": [{"K": 1, "level": "high", "score": 0.5},
                                          {"K": 1, "level": "stationary", "score": 1.0},
                                          {"K": 2, "level": "stationary", "score": 0.25}]}))
    run = {"path": "ck/transfer_s_onis.pt", "bc_step": list(range(1200)), "bc": [1.0 / (1 + i) for i in range(1200)],
           "val_step": [500, 1000], "val_score": [0.25, 0.75]}
    out = write_plots([run], ["ck/transfer_s_onis.pt", "ck/missing.pt"], [str(ev)], str(tmp_path / "plots"))
    assert sorted(os.path.relpath(p, tmp_path / "plots") for p in out) == [
        "oneshot/onis_s_onis_video.csv", "training/transfer_s_onis.csv", "validation/transfer_s_onis.csv"]
    rows = list(csv.DictReader(open(tmp_path / "plots/oneshot/onis_s_onis_video.csv")))
    assert [(r["level_index"], r["level"], r["K1"], r["K2"]) for r in rows] == [
        ("0", "stationary", "100.00", "25.00"), ("3", "high", "50.00", "")]
    train = list(csv.DictReader(open(tmp_path / "plots/training/transfer_s_onis.csv")))
    assert len(train) <= 501 and train[0]["step"] == "0" and train[-1]["step"] == "1199"
    val = list(csv.DictReader(open(tmp_path / "plots/validation/transfer_s_onis.csv")))
    assert [(v["step"], v["score"]) for v in val] == [("500", "0.2500"), ("1000", "0.7500")]
    report = next(st for st in STAGES if st.name == "report")
    declared = {o.path for o in report.outs if o.path.startswith("results/plots/")}
    in_dvc = {f for p in DVC_PLOTS if isinstance(p, dict) for d in p.values() for f in d["y"]}
    assert declared == in_dvc and len(declared) == 2 * 8 + 18


def test_drop_table_pairs_the_methods_over_their_shared_episodes():
    """The drop under non-stationarity: a method that keeps its score and one that loses half of
    it on the same seeded episodes; the drop is high minus stationary, the comparison with
    S-OnIS paired: a method equal to S-OnIS episode by episode differs by exactly 0 in every
    resample (unpaired, its interval would be as wide as the scores' spread)."""
    from onis.report.nonstationarity import drop_table

    rng = np.random.default_rng(0)
    n = 24
    base = {lv: rng.integers(0, 2, n).astype(float) for lv in ("stationary", "high")}
    ones = np.ones(n)

    def recs(scores):
        return [{"task_id": e % 4, "episode": e, "K": 1, "level": lv, "score": float(scores[lv][e])}
                for lv in scores for e in range(n)]

    ref = {"stationary": ones, "high": base["high"]}                     # falls by 1 - mean(base high)
    falls = {"stationary": ones, "high": base["high"] * 0.0}             # falls to 0 on the same episodes
    res = {("video", m): {"rows": {(1, "stationary"): {}, (1, "high"): {}}, "records": recs(s)}
           for m, s in (("S-OnIS", ref), ("BC-Z", falls), ("Same", ref))}
    text, nums = drop_table(res)
    d = nums["video"]["BC-Z"][1]
    assert d["stationary"] == 100 and d["high"] == 0 and d["drop"] == -100
    vs = d["vs_reference"]
    want = -100 * base["high"].mean()
    assert abs(vs["diff"] - want) < 1e-9 and vs["ci"][0] <= want <= vs["ci"][1] and vs["ci"][1] < 0
    assert nums["video"]["S-OnIS"][1]["vs_reference"] is None
    assert "| video | 1 | BC-Z | 100.0 | 0.0 | -100.0" in text
    assert nums["video"]["Same"][1]["vs_reference"]["ci"] == (0.0, 0.0)


def test_tables_say_where_a_baseline_reaches_s_onis():
    from onis.report.oneshot import ordering_note

    res = {("video", "S-OnIS"): {"rows": {(1, "stationary"): {"score": 0.9}, (1, "high"): {"score": 0.8}}},
           ("video", "BC-Z"): {"rows": {(1, "stationary"): {"score": 0.95}, (1, "high"): {"score": 0.5}}}}
    note = ordering_note(res, "video", [1], ["S-OnIS", "BC-Z"])
    assert "K = 1 stationary (BC-Z 95.0 vs 90.0)" in note and "high" not in note
    res[("video", "BC-Z")]["rows"][(1, "stationary")]["score"] = 0.1
    assert "above every baseline" in ordering_note(res, "video", [1], ["S-OnIS", "BC-Z"])


def test_tables_1_2_show_the_papers_model_beside_ours(tmp_path):
    """The paper-model variant's S-OnIS results are their own column of Tables 1/2, right after
    S-OnIS, with the paper's S-OnIS number in parentheses; tbl:multi_dt does not get it."""
    import json

    from onis.evaluate.harness import summarise
    from onis.report.oneshot import load_results, multi_dt_table, oneshot_table
    from onis.report.paper import PAPER_ONESHOT

    def write(name, score):
        eps = [{"task_id": t, "K": 1, "level": "stationary", "episode": 0, "seed": t, "score": score,
                "success": score == 1, "steps": 10} for t in range(8)]
        p = tmp_path / f"{name}.json"
        p.write_text(json.dumps({"method": "S-OnIS", "modality": "video", "specs": "oneshot", "episodes": eps,
                                 "summary": summarise(eps)}))
        return str(p)

    res = load_results([write("main", 1.0)], extra=[(write("vq", 0.5), "S-OnIS w/ VQ")])
    table = oneshot_table(res, "video")
    head = next(line for line in table.splitlines() if line.startswith("| K |"))
    cols = [c.strip() for c in head.strip("|").split("|")]
    assert cols[cols.index("S-OnIS") + 1] == "S-OnIS w/ VQ"
    paper = PAPER_ONESHOT["video"][(1, "stationary")]["S-OnIS"]
    row = next(line for line in table.splitlines() if line.startswith("| 1 | stationary |"))
    assert "50.0 [" in row and row.count(f"({paper:.1f})") >= 2 and "the paper's own model" in table
    assert "S-OnIS w/ VQ" not in multi_dt_table(res)


def test_every_table_method_has_its_own_fixed_colour():
    from onis.baselines.registry import BASELINES
    from onis.report.figures import METHOD_COLORS, method_color
    from onis.variants import PAPER_MODEL

    methods = {"S-OnIS", "U-OnIS", PAPER_MODEL[1], *(m for b in BASELINES.values() for m in b.methods)}
    assert methods <= set(METHOD_COLORS)                                   # no method falls to the fallback
    assert len({method_color(m) for m in methods}) == len(methods)         # and no two share a colour
    assert method_color("a row label") == method_color("a row label")      # others: stable
