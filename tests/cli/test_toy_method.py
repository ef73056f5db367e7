"""Adding a method is one module and one registration: a toy pipeline (toy_pipeline.py) registered
here runs through the real CLI entry point (``kinrec recognize/evaluate --method toy``), takes its
``[toy]`` TOML table and shows in ``--help``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from toy_pipeline import install

from kinrec.cli.main import main
from kinrec.db import ModelDB
from kinrec.recognize import method_names, unregister

SCENE = "milk_cartoon_all_small_clorox.pcd"


@pytest.fixture
def toy():
    install()
    yield
    unregister("toy")
    assert "toy" not in method_names()


@pytest.fixture(scope="module")
def db(samples_dir: Path, tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("toy") / "samples.h5"
    assert main(["train", str(samples_dir / "train"), "--db", str(path), "--json", "--jobs", "1"]) == 0
    return path


def _lines(capsys) -> list[dict]:
    return [json.loads(line) for line in capsys.readouterr().out.splitlines() if line.startswith("{")]


def test_recognize_with_the_toy(toy, db, samples_dir, tmp_path, capsys) -> None:
    rc = main(["recognize", str(samples_dir / SCENE), "--db", str(db), "--method", "toy", "--json"])
    lines = _lines(capsys)
    assert len(lines) == 3 and rc == (0 if any(r["name"] != "unknown" for r in lines) else 1)
    models = ModelDB(db).load()
    for rec in lines:  # each name is the view of the nearest height, recomputed here
        gap = np.abs(models.sizes[:, 2] - rec["size"][2])
        expected = str(models.names[int(np.argmin(gap))]) if gap.min() <= 0.05 else "unknown"
        assert rec["name"] == expected and rec["distance"] == pytest.approx(gap.min(), abs=1e-5)
    # the method's own TOML table: nothing is within 0 m
    cfg = tmp_path / "toy.toml"
    cfg.write_text("[toy]\nmax_height_difference = 0.0\n")
    rc = main(["recognize", str(samples_dir / SCENE), "--db", str(db), "-m", "toy", "--config", str(cfg),
               "--json"])
    assert rc == 1 and all(r["name"] == "unknown" for r in _lines(capsys))
    cfg.write_text("[toy]\nmax_height = 1\n")
    assert main(["recognize", str(samples_dir / SCENE), "--db", str(db), "-m", "toy", "--config", str(cfg)]) == 2
    assert "max_height" in capsys.readouterr().err


def test_evaluate_with_the_toy(toy, samples_dir, tmp_path, capsys) -> None:
    out = tmp_path / "report"
    rc = main(["evaluate", str(samples_dir / "train"), "--split", "even-odd", "--method", "toy", "--out",
               str(out), "--json", "--no-plots"])
    assert rc == 0
    report = json.loads((out / "report.json").read_text())
    assert report["method"] == "toy" and report["kind"] == "views"
    # even-odd: the odd views of the three objects with 3 views are tested (milk has one)
    assert report["summary"]["n_frames"] == 3 and len(report["detections"]) == 3
    names = {"milk", "vfh_100.919.00", "vfh_200.921.07", "vfh_401.431.44", "unknown"}
    assert {d["predicted"] for d in report["detections"]} <= names
    assert all(d["distance"] is None or d["distance"] <= 0.05 for d in report["detections"]
               if d["predicted"] != "unknown")


def test_help_lists_registered_methods(toy, capsys, monkeypatch) -> None:
    monkeypatch.setenv("COLUMNS", "250")
    for command in ("recognize", "evaluate"):
        assert main([command, "--help"]) == 0
        text = capsys.readouterr().out
        assert "toy (names each object" in " ".join(text.split()) and "fpfh-hue" in text


def test_unknown_method_lists_the_registered_ones(db, samples_dir, capsys) -> None:
    assert main(["recognize", str(samples_dir / SCENE), "--db", str(db), "--method", "nope"]) == 2
    err = capsys.readouterr().err
    assert "unknown method 'nope'" in err and "vfh, fpfh-hue" in err and "toy" not in err
