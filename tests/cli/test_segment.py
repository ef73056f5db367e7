"""``kinrec segment`` through ``kinrec.cli.main.main``: tables, JSON lines, output files, config, errors."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from kinrec.cli.main import main

SAMPLE = Path(__file__).resolve().parents[2] / "samples" / "milk_cartoon_all_small_clorox.pcd"


@pytest.fixture(scope="module")
def sample() -> Path:
    if not SAMPLE.exists():
        pytest.skip(f"needs {SAMPLE}")
    return SAMPLE


def _json_lines(capsys) -> list[dict]:
    return [json.loads(line) for line in capsys.readouterr().out.splitlines() if line.strip()]


def test_demo_scene_table_and_objects(sample, capsys):
    assert main(["segment", str(sample)]) == 0
    out = capsys.readouterr().out
    assert "1 table(s)" in out and "object" in out


@pytest.mark.parametrize("method", ["auto", "plane", "tables"])
def test_json_record(sample, capsys, method):
    assert main(["segment", str(sample), "--json", "--method", method]) == 0
    (rec,) = _json_lines(capsys)
    assert rec["scene"] == str(sample) and rec["method"] == method
    assert len(rec["tables"]) >= 1
    a, b, c, d = rec["tables"][0]["plane"]
    assert d > 0 and abs(a * a + b * b + c * c - 1) < 1e-4 and rec["tables"][0]["inliers"] > 1000
    # The milk carton, the detergent and the bleach bottle stand on the floor-table of this scene.
    assert len(rec["objects"]) >= 3
    sizes = [o["n_points"] for o in rec["objects"]]
    assert sizes == sorted(sizes, reverse=True)
    for i, obj in enumerate(rec["objects"]):
        assert obj["index"] == i
        assert len(obj["centroid"]) == 3 and len(obj["size"]) == 3 and len(obj["bbox"]) == 4
        assert 0.15 < obj["size"][2] < 0.35 if i < 3 else True  # bottles and carton are 20-27 cm tall
    assert rec["ms"]["total"] > 0


def test_out_dir_files(sample, tmp_path, capsys):
    assert main(["segment", str(sample), "--out", str(tmp_path), "--json"]) == 0
    (rec,) = _json_lines(capsys)
    n = len(rec["objects"])
    stem = sample.stem
    labels = cv2.imread(str(tmp_path / f"{stem}_labels.png"), cv2.IMREAD_UNCHANGED)
    assert labels.dtype == np.uint16 and labels.shape == (480, 640)
    assert sorted(np.unique(labels).tolist()) == list(range(n + 1))
    for obj in rec["objects"]:
        assert np.count_nonzero(labels == obj["index"] + 1) == obj["n_points"]
        u0, v0, u1, v1 = obj["bbox"]
        rows, cols = np.nonzero(labels == obj["index"] + 1)
        assert (u0, v0, u1, v1) == (cols.min(), rows.min(), cols.max(), rows.max())
    overlay = cv2.imread(str(tmp_path / f"{stem}_overlay.png"))
    assert overlay.shape == (480, 640, 3)
    from kinrec.io.pcd import read_pcd

    for obj in rec["objects"]:
        part = read_pcd(tmp_path / f"{stem}_object{obj['index']}.pcd")
        assert len(part) == obj["n_points"] and part.colors is not None
        np.testing.assert_allclose(part.points.mean(axis=0), obj["centroid"], atol=1e-3)
    assert len(list(tmp_path.glob("*_object*.pcd"))) == n


def test_config_file_and_options(sample, tmp_path, capsys):
    toml = tmp_path / "seg.toml"
    toml.write_text("[segment]\nheight_min = 0.22\n")
    assert main(["segment", str(sample), "--json", "--config", str(toml)]) == 0
    high = _json_lines(capsys)[0]
    assert main(["segment", str(sample), "--json"]) == 0
    base = _json_lines(capsys)[0]
    assert sum(o["n_points"] for o in high["objects"]) < 0.3 * sum(o["n_points"] for o in base["objects"])
    assert main(["segment", str(sample), "--json", "--config", str(toml), "--height-min", "0.01"]) == 0
    assert _json_lines(capsys)[0]["objects"] == base["objects"]  # the option beats the file


def test_errors_exit_2(sample, tmp_path, capsys):
    assert main(["segment", str(tmp_path / "missing.pcd")]) == 2
    bad = tmp_path / "bad.pcd"
    bad.write_text("not a pcd\n")
    assert main(["segment", str(bad)]) == 2
    assert "bad.pcd" in capsys.readouterr().err
    assert main(["segment", str(sample), "--method", "lccp"]) == 2
    toml = tmp_path / "x.toml"
    toml.write_text("no_such_field = 1\n")
    assert main(["segment", str(sample), "--config", str(toml)]) == 2
    assert "no_such_field" in capsys.readouterr().err


def test_folder_of_scenes(sample, tmp_path, capsys):
    import shutil

    shutil.copy(sample, tmp_path / "a.pcd")
    shutil.copy(sample, tmp_path / "b.pcd")
    assert main(["segment", str(tmp_path), "--json"]) == 0
    recs = _json_lines(capsys)
    assert [Path(r["scene"]).name for r in recs] == ["a.pcd", "b.pcd"]


def test_rgbd_pair_scene(tmp_path, capsys):
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "segment"))
    from segment_synthetic import render

    from kinrec.io import write_rgbd

    frame, _ = render([((-0.15, -0.05, 0), (-0.05, 0.05, 0.1)), ((0.05, -0.05, 0), (0.15, 0.06, 0.15))])
    write_rgbd(tmp_path / "scene", frame)
    assert main(["segment", str(tmp_path / "scene_rgb.png"), "--json", "--out", str(tmp_path / "out")]) == 0
    (rec,) = _json_lines(capsys)
    assert len(rec["tables"]) == 1 and len(rec["objects"]) == 2
    assert [round(o["size"][2], 2) for o in rec["objects"]] == [0.15, 0.10]
    # Named by the pair's stem (scene), not the colour file's (scene_rgb).
    labels = cv2.imread(str(tmp_path / "out" / "scene_labels.png"), cv2.IMREAD_UNCHANGED)
    assert labels.shape == (240, 320) and labels.max() == 2
