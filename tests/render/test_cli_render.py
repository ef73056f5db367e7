"""`kinrec render` through the CLI: files written, one JSON line, bad input as one line and exit 2."""

from __future__ import annotations

import json

from kinrec.cli.main import main


def test_render_views_and_scene_write_their_files(tmp_path, capsys):
    out = tmp_path / "views"
    assert main(["render", "can", "--out", str(out), "--views", "2", "--resolution", "160x120", "--json"]) == 0
    line = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert line["object"] == "can" and line["views"] == 2
    assert sorted(p.name for p in (out / "can").glob("view_000*")) == [
        "view_000_depth.png", "view_000_mask.png", "view_000_pose.json", "view_000_rgb.png"]
    assert json.loads((out / "can" / "camera.json").read_text())["fx"] == 525 / 4
    scenes = tmp_path / "scenes"
    assert main(["render", "scene", "--objects", "can,box", "--out", str(scenes), "--count", "1",
                 "--resolution", "160x120", "--json"]) == 0
    assert json.loads(capsys.readouterr().out.strip())["scenes"] == 1
    assert (scenes / "scene_000.pcd").is_file() and (scenes / "groundtruth.json").is_file()


def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys):
    cases = [["render", "teapot", "--out", str(tmp_path)],
             ["render", str(tmp_path / "missing.ply"), "--out", str(tmp_path)],
             ["render", "can", "--out", str(tmp_path), "--resolution", "big"],
             ["render", "can", "--out", str(tmp_path), "--noise", "gaussian"],
             ["render", "scene", "--out", str(tmp_path)],
             ["render", "scene", "--objects", "can", "--clutter", "mid", "--out", str(tmp_path)],
             ["render", "scene", "--objects", "can", "--distance", "1.5,0.5", "--out", str(tmp_path)],
             ["render", "can", "--distance", "far", "--out", str(tmp_path)]]
    for argv in cases:
        assert main(argv) == 2, argv
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("kinrec: error: "), (argv, err)
