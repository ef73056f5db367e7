"""`kinrec db info|list|show|remove|export`: output, JSON Lines and exit codes."""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np
import pytest

from kinrec.cli import console as cli_console
from kinrec.cli.main import main
from kinrec.db import SCHEMA_VERSION, ModelDB, ViewRecord


def _view(rng: np.random.Generator, name: str, category: str, color: str, i: int) -> ViewRecord:
    m = 20 + i
    return ViewRecord(
        name=name, category=category, color=color,
        descriptors={"vfh": rng.random(308, dtype=np.float32), "crh": rng.random(90, dtype=np.float32)},
        cloud=rng.normal(size=(m, 3)).astype(np.float32), centroid=rng.normal(size=3), size=rng.random(3),
        n_points=10 * m, pose=np.eye(4) if i % 2 else None, source=f"train/{name}_{i}.pcd",
        meta={"angle": str(30 * i)},
    )


@pytest.fixture
def db_file(tmp_path: Path) -> Path:
    rng = np.random.default_rng(7)
    path = tmp_path / "models.h5"
    db = ModelDB.create(path)
    db.append([_view(rng, "coke_can_1", "soda_can", "cola", i) for i in range(3)]
              + [_view(rng, "milk", "carton", "", i) for i in range(2)])
    db.set_stats({"accept": 40.0, "unknown": 63.9})
    return path


@pytest.fixture(autouse=True)
def wide_console(monkeypatch) -> None:
    """Tables wrap at the 80 columns of a non-terminal; widen so assertions see whole paths."""
    monkeypatch.setattr(cli_console.console, "_width", 250)
    monkeypatch.setattr(cli_console.err_console, "_width", 250)


def run(capsys, *argv: str) -> tuple[int, str, str]:
    rc = main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


def test_info_text_and_json(capsys, db_file: Path) -> None:
    rc, out, _ = run(capsys, "db", "info", str(db_file))
    assert rc == 0
    assert "kinrec-model-db" in out and "vfh (308)" in out and "accept" in out
    rc, out, _ = run(capsys, "db", "info", str(db_file), "--json")
    assert rc == 0
    lines = out.splitlines()
    assert len(lines) == 1
    info = json.loads(lines[0])
    assert info["n_views"] == 5 and info["n_objects"] == 2 and info["schema_version"] == SCHEMA_VERSION
    assert info["descriptors"] == {"crh": 90, "vfh": 308} and info["size_bytes"] == db_file.stat().st_size


def test_list_text_and_json(capsys, db_file: Path) -> None:
    rc, out, _ = run(capsys, "db", "list", str(db_file))
    assert rc == 0 and "coke_can_1" in out and "soda_can" in out and "carton" in out
    rc, out, _ = run(capsys, "db", "list", str(db_file), "--json")
    rows = [json.loads(line) for line in out.splitlines()]
    assert rows == [{"name": "coke_can_1", "category": "soda_can", "color": "cola", "views": 3},
                    {"name": "milk", "category": "carton", "color": "", "views": 2}]


def test_list_of_empty_database(capsys, tmp_path: Path) -> None:
    path = tmp_path / "empty.h5"
    ModelDB.create(path)
    rc, out, err = run(capsys, "db", "list", str(path))
    assert rc == 0 and "no objects" in err
    rc, out, _ = run(capsys, "db", "list", str(path), "--json")
    assert rc == 0 and out == ""


def test_show_text_and_json(capsys, db_file: Path) -> None:
    rc, out, _ = run(capsys, "db", "show", str(db_file), "coke_can_1")
    assert rc == 0
    assert "coke_can_1" in out and "vfh (308)" in out
    for i in range(3):
        assert f"coke_can_1_{i}.pcd" in out
    rc, out, _ = run(capsys, "db", "show", str(db_file), "coke_can_1", "--json")
    rows = [json.loads(line) for line in out.splitlines()]
    stored = ModelDB(db_file).views_of("coke_can_1")
    assert len(rows) == 3
    for row, view in zip(rows, stored):
        assert row["source"] == view.source and row["n_points"] == view.n_points
        assert row["cloud_points"] == len(view.cloud) and row["meta"] == view.meta
        assert np.array_equal(np.array(row["descriptors"]["vfh"], np.float32), view.descriptors["vfh"])
        assert (row["pose"] is None) == (view.pose is None)


def test_show_unknown_object_exits_2(capsys, db_file: Path) -> None:
    rc, out, err = run(capsys, "db", "show", str(db_file), "pepsi")
    assert rc == 2 and out == ""
    assert err.strip() == f"kinrec: error: {db_file}: no object named 'pepsi' (see `kinrec db list`)"


def test_remove(capsys, db_file: Path) -> None:
    rc, out, _ = run(capsys, "db", "remove", str(db_file), "milk")
    assert rc == 0 and "removed 2 views of milk" in out
    assert [o[0] for o in ModelDB(db_file).list_objects()] == ["coke_can_1"]
    rc, _, err = run(capsys, "db", "remove", str(db_file), "milk")
    assert rc == 2 and "no object named 'milk'" in err
    assert ModelDB(db_file).info()["n_views"] == 3


def test_export_to_file_and_stdout(capsys, db_file: Path, tmp_path: Path) -> None:
    out_file = tmp_path / "dump.txt"
    rc, _, err = run(capsys, "db", "export", str(db_file), str(out_file))
    assert rc == 0 and "wrote 5 views" in err
    text = out_file.read_text(encoding="utf-8")
    rc, out, _ = run(capsys, "db", "export", str(db_file), "-")
    assert rc == 0 and out == text
    blocks = text.split("\n\n")[1:]
    assert len(blocks) == 5
    stored = ModelDB(db_file).views_of("coke_can_1")
    first = dict(line.split(": ", 1) for line in blocks[0].splitlines()[1:])
    assert first["name"] == "coke_can_1" and first["meta.angle"] == "0" and first["pose"] == "unknown"
    values = np.array(first["vfh (308)"].split(), dtype=np.float32)
    np.testing.assert_array_equal(values, stored[0].descriptors["vfh"])


def test_export_to_unwritable_place_exits_2(capsys, db_file: Path, tmp_path: Path) -> None:
    rc, _, err = run(capsys, "db", "export", str(db_file), str(tmp_path / "no" / "such" / "dir.txt"))
    assert rc == 2 and err.startswith("kinrec: error:") and "Traceback" not in err


@pytest.mark.parametrize("command", [["info"], ["list"], ["show", "x"], ["remove", "x"], ["export", "-"]])
@pytest.mark.parametrize("kind", ["missing", "text", "foreign", "newer"])
def test_bad_database_exits_2_with_one_line(capsys, tmp_path: Path, command: list[str], kind: str) -> None:
    path = tmp_path / "bad.h5"
    if kind == "text":
        path.write_text("not a database\n")
    elif kind == "foreign":
        with h5py.File(path, "w") as f:
            f["x"] = np.arange(3)
    elif kind == "newer":
        ModelDB.create(path)
        with h5py.File(path, "r+") as f:
            f.attrs["schema_version"] = np.int64(SCHEMA_VERSION + 1)
    rc, out, err = run(capsys, "db", command[0], str(path), *command[1:])
    assert rc == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"kinrec: error: {path}: ")


def test_missing_argument_is_a_usage_error(capsys) -> None:
    rc, _, err = run(capsys, "db", "show")
    assert rc == 2 and "Missing argument" in err
