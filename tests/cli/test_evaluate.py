"""`kinrec evaluate` on synthetic datasets through a fake recogniser: exit codes, files, --json."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "evaluate"))
from evaluate_fakes import COLORS, install, make_scene_dataset, make_view_dataset  # noqa: E402

from kinrec.cli.main import main  # noqa: E402

VIEWS = {"a": [COLORS["red_box"]] * 4, "b": [COLORS["green_can"]] * 4}


@pytest.fixture
def views(tmp_path, monkeypatch):
    install(monkeypatch)
    return make_view_dataset(tmp_path / "views", VIEWS)


def test_even_odd_writes_report_and_json(views, tmp_path, capsys):
    out = tmp_path / "out"
    rc = main(["evaluate", str(views), "--split", "even-odd", "--out", str(out), "--json"])
    assert rc == 0
    line = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert line["summary"]["accuracy"] == 1.0 and line["summary"]["f1"] == 1.0
    report = json.loads((out / "report.json").read_text())
    assert report["summary"] == line["summary"] and len(report["detections"]) == 4
    assert {"scene", "truth", "predicted", "confidence", "distance_m"} <= set(report["detections"][0])
    assert (out / "roc.png").exists() and (out / "report.md").exists()


def test_min_f1_and_terminal_summary(views, tmp_path, capsys):
    rc = main(["evaluate", str(views), "--split", "kfold:2", "--out", str(tmp_path / "o"), "--min-f1", "0.5",
               "--no-plots"])
    assert rc == 0
    text = capsys.readouterr().out
    assert "Summary" in text and "By object distance" in text and "Timing" in text
    assert not (tmp_path / "o" / "roc.png").exists()
    rc = main(["evaluate", str(views), "--split", "even-odd", "--unknown", "a,b", "--out",
               str(tmp_path / "o2"), "--min-f1", "0.5", "--json"])
    assert rc == 1  # nothing known: F1 undefined, below any bar


def test_scene_dataset_and_errors(tmp_path, monkeypatch, capsys):
    install(monkeypatch)
    folder = make_scene_dataset(tmp_path, {"s0": [("red_box", COLORS["red_box"], 0.8)],
                                           "s1": [("red_box", COLORS["red_box"], 1.0)]})
    rc = main(["evaluate", str(folder), "--split", "leave-one-scene-out", "--out", str(tmp_path / "o"),
               "--json", "--no-plots"])
    assert rc == 0
    assert json.loads(capsys.readouterr().out.splitlines()[-1])["summary"]["recall"] == 1.0
    assert main(["evaluate", str(folder), "--out", str(tmp_path / "o")]) == 2  # no --db, no --split
    err = capsys.readouterr().err
    assert "kinrec: error:" in err and "--db" in err
    assert main(["evaluate", str(folder), "--split", "even-odd"]) == 2
    assert "view datasets" in capsys.readouterr().err
    missing_gt = str(tmp_path / "nope.json")
    assert main(["evaluate", str(folder), "--split", "loso", "--groundtruth", missing_gt]) == 2
    assert "not found" in capsys.readouterr().err
    assert main(["evaluate", str(tmp_path / "missing"), "--split", "loso"]) == 2
