"""Issue 11 through the CLI: --depth-scale / --intrinsics / --camera / --strict, unique outputs, one
`scene` convention, no-scenes message, an annotated RGB-D dataset trained and evaluated, fast --help."""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import pytest

from kinrec.cli.main import main

_IO_TESTS = Path(__file__).resolve().parents[1] / "io"


def _module(name: str):  # noqa: ANN202 - the io tests' synthetic writers, without copying them
    spec = importlib.util.spec_from_file_location(name, _IO_TESTS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.path.insert(0, str(_IO_TESTS))
    try:
        spec.loader.exec_module(module)
    finally:
        sys.path.remove(str(_IO_TESTS))
    return module


syn = _module("rgbd_synthetic")
BOX = ((-0.05, -0.05, 0.0), (0.05, 0.05, 0.12))


def _json_lines(text: str) -> list[dict]:
    return [json.loads(line) for line in text.splitlines() if line.startswith("{")]


def _tenth_mm_scene(folder: Path) -> Path:
    depth_m, color, _, intr = syn.table_scene([BOX])
    syn.write_pair(folder / "000002-color.png", folder / "000002-depth.png", syn.depth_units(depth_m, 1e-4), color)
    camera = syn.kinrec_camera(intr)
    del camera["depth_scale"]
    syn.write_json(folder / "camera.json", camera)
    return folder / "000002-color.png"


def test_depth_scale_strict_and_intrinsics(tmp_path, capsys):
    scene = _tenth_mm_scene(tmp_path / "ycb")
    assert main(["segment", str(scene), "--json", "--method", "plane"]) == 0
    captured = capsys.readouterr()
    assert "try --depth-scale 0.0001" in captured.err and _json_lines(captured.out)[0]["objects"] == []

    assert main(["segment", str(scene), "--json", "--method", "plane", "--depth-scale", "0.0001"]) == 0
    captured = capsys.readouterr()
    (rec,) = _json_lines(captured.out)
    assert rec["scene"] == str(scene) and len(rec["objects"]) == 1 and "depth-scale" not in captured.err

    assert main(["segment", str(scene), "--strict"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("kinrec: error:") and "000002-depth.png" in err and len(err.strip().splitlines()) == 1

    for bad in (["--intrinsics", "1,2,3"], ["--depth-scale", "-1"], ["--camera", str(tmp_path / "nope.json")]):
        assert main(["segment", str(scene), *bad]) == 2, bad
        assert capsys.readouterr().err.startswith("kinrec: error:")

    # --intrinsics and --camera replace the camera file (here: one with the wrong focal length)
    syn.write_json(scene.parent / "camera.json", {"fx": 900, "fy": 900, "cx": 1, "cy": 1, "depth_scale": 1e-4})
    right = syn.write_json(tmp_path / "right.json", {**syn.kinrec_camera(syn.table_scene([BOX])[3]),
                                                     "depth_scale": 1e-4})
    sizes = []
    for extra in (["--camera", str(right)], ["--intrinsics", "262.5,262.5,159.5,119.5"]):
        assert main(["segment", str(scene), "--json", "--method", "plane", *extra]) == 0
        (rec,) = _json_lines(capsys.readouterr().out)
        sizes.append(rec["objects"][0]["size"][2])
    assert sizes == [pytest.approx(0.12, abs=0.02)] * 2


def test_colliding_stems_keep_both_outputs_and_say_so(tmp_path, capsys):
    scenes = [_tenth_mm_scene(tmp_path / d) for d in ("a", "b")]
    out = tmp_path / "out"
    (out / "a_000002-color_object7.pcd").parent.mkdir()
    (out / "a_000002-color_object7.pcd").write_text("stale")
    assert main(["segment", *map(str, scenes), "--out", str(out), "--depth-scale", "0.0001", "--method",
                 "plane"]) == 0
    err = capsys.readouterr().err
    assert "a_000002-color_*" in err and "b_000002-color_*" in err
    names = sorted(p.name for p in out.iterdir())
    assert names == sorted(f"{s}_{k}" for s in ("a_000002-color", "b_000002-color")
                           for k in ("object0.pcd", "labels.png", "overlay.png"))


def test_no_scenes_found_lists_the_names(tmp_path, capsys):
    (tmp_path / "readme.txt").write_text("x")
    assert main(["segment", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "no scenes found" in err and "<stem>.color.png + <stem>.depth.png" in err and "rgb/<name>.png" in err


def _annotated(root: Path, *, boxes_only: bool = False) -> Path:
    masks = _module("test_masks")
    masks._annotated_dataset(root)
    if boxes_only:
        gt = json.loads((root / "groundtruth.json").read_text())
        for sc in gt["scenes"].values():
            for o in sc["objects"]:
                del o["mask_labels"]
                o["bbox"] = [0, 0, 10, 10]
        (root / "groundtruth.json").write_text(json.dumps(gt))
    return root


def test_annotated_rgbd_dataset_trains_and_evaluates_through_the_cli(tmp_path, capsys):
    root = _annotated(tmp_path / "ds")
    db = tmp_path / "m.h5"
    assert main(["train", str(root), "--db", str(db), "--json", "--jobs", "1"]) == 0
    (summary,) = _json_lines(capsys.readouterr().out)
    assert summary["views_added"] == 8 and summary["objects"] == 2
    out = tmp_path / "report"
    assert main(["evaluate", str(root), "--split", "leave-one-scene-out", "--out", str(out), "--json",
                 "--no-plots", "--jobs", "1"]) == 0
    (rec,) = _json_lines(capsys.readouterr().out)
    assert rec["summary"]["n_frames"] == 4 and rec["summary"]["n_gt"] == 8
    assert (out / "report.json").is_file()
    assert main(["recognize", str(root / "scene00.png"), "--db", str(db), "--json"]) in (0, 1)
    recs = _json_lines(capsys.readouterr().out)
    assert recs and all(r["scene"] == str(root / "scene00.png") for r in recs)


def test_evaluate_with_no_usable_frame_is_an_input_error(tmp_path, capsys):
    root = _annotated(tmp_path / "ds", boxes_only=True)  # no masks: no fold has a training view
    out = tmp_path / "report"
    assert main(["evaluate", str(root), "--split", "leave-one-scene-out", "--out", str(out), "--no-plots",
                 "--jobs", "1"]) == 2
    err = capsys.readouterr().err
    assert "no frame could be scored" in err and len(err.strip().splitlines()) == 1
    assert not (out / "report.json").exists()


def test_help_and_version_import_no_command():
    code = ("import sys; from kinrec.cli.main import main; rc = main(['--help']); main(['--version']); "
            "heavy = [m for m in ('numpy', 'open3d', 'cv2', 'kinrec.cli.segment', 'kinrec.recognize') "
            "if m in sys.modules]; print('HEAVY', heavy)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120).stdout
    assert "HEAVY []" in out and "segment" in out and "kinrec 0.1.0" in out


def test_short_help_lines_match_the_modules():
    import ast

    from kinrec.cli.main import COMMANDS

    for name, (module, short) in COMMANDS.items():
        source = (Path(__file__).resolve().parents[2] / "kinrec" / "cli" / f"{module}.py").read_text()
        first = (ast.get_docstring(ast.parse(source)) or "").split("\n")[0]
        assert short == first, name


def test_every_frame_reading_command_has_the_options(capsys, monkeypatch):
    monkeypatch.setenv("COLUMNS", "250")
    for name in ("segment", "describe", "train", "recognize", "evaluate"):
        assert main([name, "--help"]) == 0
        out = capsys.readouterr().out
        for option in ("--depth-scale", "--intrinsics", "--camera", "--strict"):
            assert option in out, (name, option)


def test_shell_completion_is_on_and_completes_command_names():
    import os

    kinrec = str(Path(sys.executable).with_name("kinrec"))
    script = subprocess.run([kinrec, "--show-completion", "bash"], capture_output=True, text=True, timeout=120)
    assert script.returncode == 0 and "_kinrec_completion" in script.stdout
    env = {**os.environ, "_KINREC_COMPLETE": "complete_bash", "COMP_WORDS": "kinrec eva", "COMP_CWORD": "1"}
    done = subprocess.run([kinrec], capture_output=True, text=True, timeout=120, env=env)
    assert done.stdout.split() == ["evaluate"]
