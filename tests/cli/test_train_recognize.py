"""`kinrec train` and `kinrec recognize` end to end, through the CLI entry point."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from kinrec.cli.main import main
from kinrec.frame import Frame
from kinrec.io.pcd import write_pcd

SCENE = "milk_cartoon_all_small_clorox.pcd"


def _lines(out: str) -> list[dict]:
    return [json.loads(line) for line in out.splitlines() if line.strip()]


@pytest.fixture(scope="module")
def demo_db(tmp_path_factory, samples_dir: Path) -> Path:
    db = tmp_path_factory.mktemp("db") / "demo.h5"
    assert main(["train", str(samples_dir / "train"), "--db", str(db), "--json"]) == 0
    return db


def test_train_summary(tmp_path: Path, samples_dir: Path, capsys) -> None:
    db = tmp_path / "m.h5"
    assert main(["train", str(samples_dir / "train"), "--db", str(db), "--json"]) == 0
    summary = _lines(capsys.readouterr().out)[-1]
    n_views = sum(1 for _ in (samples_dir / "train").glob("*/*.pcd"))
    assert summary["views_added"] == n_views and summary["objects"] == 4 and db.exists()
    assert 0 < summary["thresholds"]["vfh_unknown"] < 1000
    # --append adds without touching the first views.
    assert main(["train", str(samples_dir / "train"), "--db", str(db), "--append", "--json"]) == 0
    assert _lines(capsys.readouterr().out)[-1]["views_total"] == 2 * n_views


def test_recognize_names_the_milk_carton(demo_db: Path, samples_dir: Path, tmp_path: Path, capsys) -> None:
    rc = main(["recognize", str(samples_dir / SCENE), "--db", str(demo_db), "--json", "--out", str(tmp_path)])
    assert rc == 0
    recs = _lines(capsys.readouterr().out)
    for key in ("scene", "index", "name", "category", "color", "distance", "confidence", "pose", "centroid",
                "size", "hypotheses", "ms"):
        assert key in recs[0]
    milk = [r for r in recs if r["name"] == "milk"]
    assert milk, recs
    best = max(milk, key=lambda r: r["confidence"])
    # The carton stands at about (-0.06, -0.13, 0.78) m in PCL's scene; its pose is a rigid transform.
    assert np.linalg.norm(np.array(best["centroid"]) - [-0.06, -0.13, 0.78]) < 0.05
    pose = np.array(best["pose"])
    np.testing.assert_allclose(pose[:3, :3] @ pose[:3, :3].T, np.eye(3), atol=1e-5)
    labels = cv2.imread(str(tmp_path / "milk_cartoon_all_small_clorox_labels.png"), cv2.IMREAD_UNCHANGED)
    assert labels.dtype == np.uint16 and labels.shape == (480, 640)
    assert set(np.unique(labels)) == {0} | {r["index"] + 1 for r in recs}
    assert (tmp_path / "milk_cartoon_all_small_clorox_overlay.png").exists()


def test_min_confidence_is_the_one_accept_knob_of_fused(demo_db: Path, samples_dir: Path, capsys) -> None:
    scene = str(samples_dir / SCENE)
    assert main(["recognize", scene, "--db", str(demo_db), "--method", "fused", "--min-confidence", "0",
                 "--json"]) == 0
    accepted = [r for r in _lines(capsys.readouterr().out) if r["index"] is not None]
    assert accepted and all(r["name"] != "unknown" for r in accepted)
    assert all(0.0 <= r["confidence"] <= 1.0 for r in accepted)  # a probability
    assert main(["recognize", scene, "--db", str(demo_db), "--method", "fused", "--min-confidence", "1.01",
                 "--json"]) == 1  # nothing reaches a probability above 1
    assert all(r["name"] == "unknown" for r in _lines(capsys.readouterr().out) if r["index"] is not None)


def test_scene_without_objects_exits_1(demo_db: Path, tmp_path: Path, capsys) -> None:
    # An organised frame of an empty table: a plane 0.8 m below-forward of the camera.
    h, w = 120, 160
    v, u = np.mgrid[0:h, 0:w]
    z = np.full((h, w), 0.9, np.float32)
    x = (u - w / 2) * z / 130.0
    y = (v - h / 2) * z / 130.0
    pts = np.stack([x, y, z], axis=-1).reshape(-1, 3).astype(np.float32)
    write_pcd(tmp_path / "empty.pcd", Frame(points=pts, shape=(h, w)))
    rc = main(["recognize", str(tmp_path / "empty.pcd"), "--db", str(demo_db), "--json"])
    assert rc == 1
    recs = _lines(capsys.readouterr().out)
    assert recs == [{"scene": str(tmp_path / "empty.pcd"), "index": None, "ms": recs[0]["ms"]}]


def test_corrupt_database_is_one_line_exit_2(tmp_path: Path, samples_dir: Path, capsys) -> None:
    bad = tmp_path / "bad.h5"
    bad.write_bytes(b"\x89HDF\r\n\x1a\n" + b"\0" * 64)
    rc = main(["recognize", str(samples_dir / SCENE), "--db", str(bad)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "bad.h5" in err[0] and "Traceback" not in err[0]


def _pcl_vfh_file(path: Path) -> None:
    """A descriptor file as PCL's VFH tutorial writes beside each view: one point of 308 ``vfh`` bins."""
    values = " ".join(["0.5"] * 308)
    path.write_text("# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS vfh\nSIZE 4\nTYPE F\n"
                    f"COUNT 308\nWIDTH 1\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 1\nDATA ascii\n{values}\n")


def test_train_skips_descriptor_files(samples_dir: Path, tmp_path: Path, capsys) -> None:
    """PCL's *_vfh.pcd descriptor files beside the views (as in its vfh_views data): skipped with a note."""
    ds = tmp_path / "ds" / "obj"
    ds.mkdir(parents=True)
    for f in sorted((samples_dir / "train" / "vfh_100.919.00").glob("*.pcd")):
        (ds / f.name).write_bytes(f.read_bytes())
        _pcl_vfh_file(ds / f"{f.stem}_vfh.pcd")
    assert main(["train", str(tmp_path / "ds"), "--db", str(tmp_path / "v.h5"), "--json"]) == 0
    summary = _lines(capsys.readouterr().out)[-1]
    assert summary["views_added"] == 3 and summary["skipped"] == 3


def test_recognize_oni_stream(demo_db: Path, tmp_path: Path, capsys) -> None:
    """`recognize --oni` runs to completion on a real OpenNI2 recording of the Dummy device."""
    pytest.importorskip("openni", reason="needs the 'openni' Python bindings")
    import subprocess
    import sys

    # Recorded in a fresh process: the Dummy device, opened again after the OpenNI2 tests that ran
    # in this one, has hung inside oniWaitForAnyStream (a CI run stopped there for 10 minutes).
    code = ("import sys\nfrom kinrec.io.openni import OpenNIUnavailable, record_oni\n"
            "try:\n    print(record_oni(sys.argv[1], 6))\n"
            "except OpenNIUnavailable as exc:\n    print('unavailable', exc.message)\n")
    out = subprocess.run([sys.executable, "-c", code, str(tmp_path / "dummy.oni")], capture_output=True,
                         text=True, timeout=120, check=True).stdout.strip()
    if out.startswith("unavailable"):
        pytest.skip(f"needs the OpenNI2 runtime (libopenni2-0): {out}")
    n = int(out.splitlines()[-1])
    rc = main(["recognize", "--oni", str(tmp_path / "dummy.oni"), "--db", str(demo_db), "--json", "--vote", "3"])
    recs = _lines(capsys.readouterr().out)
    assert rc == 1  # the Dummy device shows no table: nothing recognised
    assert len(recs) == n and all("objects" in r and "fps" in r for r in recs)


def test_ctrl_c_ends_live_recognition_as_usual(demo_db: Path) -> None:
    """Ctrl-C is how a live `recognize --device` run ends: streams closed, usual exit code, no traceback."""
    pytest.importorskip("openni", reason="needs the 'openni' Python bindings")
    import signal
    import subprocess
    import sys
    import time

    from kinrec.io.openni import DUMMY_URI, OpenNIUnavailable, list_devices

    try:
        list_devices()
    except OpenNIUnavailable as exc:
        pytest.skip(f"needs the OpenNI2 runtime (libopenni2-0): {exc.message}")
    # As in the capture test: a runner started in the background ignores SIGINT, and children inherit it.
    code = ("import signal, sys; signal.signal(signal.SIGINT, signal.default_int_handler); "
            "from kinrec.cli.main import main; sys.exit(main(sys.argv[1:]))")
    proc = subprocess.Popen([sys.executable, "-c", code, "recognize", "--device", DUMMY_URI, "--db", str(demo_db),
                             "--json"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    lines: list[str] = []
    deadline = time.monotonic() + 30
    assert proc.stdout is not None
    while time.monotonic() < deadline and len(lines) < 3:
        line = proc.stdout.readline()
        if not line:
            break
        lines.append(line)
    proc.send_signal(signal.SIGINT)
    rest, stderr = proc.communicate(timeout=30)
    records = _lines("".join(lines) + rest)
    assert len(records) >= 3 and all("objects" in r for r in records)
    assert proc.returncode == 1, stderr  # the Dummy device shows no table: nothing recognised
    assert "Traceback" not in stderr and "interrupted" not in stderr


def test_recognize_fused_loads_every_stored_descriptor(demo_db: Path, samples_dir: Path, tmp_path: Path,
                                                      capsys, monkeypatch) -> None:
    """``--method fused`` combines whatever the database holds: ``recognize`` loads every key for it
    (other methods load only their own, docs/scale.md)."""
    from kinrec.db import ModelDB

    loaded: list[set[str]] = []
    real_load = ModelDB.load

    def spying_load(self, descriptors=None):
        models = real_load(self, descriptors)
        loaded.append(set(models.descriptors))
        return models

    monkeypatch.setattr(ModelDB, "load", spying_load)
    stored = set(real_load(ModelDB(demo_db)).descriptors)
    rc = main(["recognize", str(samples_dir / SCENE), "--db", str(demo_db), "--method", "fused", "--json",
               "--out", str(tmp_path)])
    assert rc == 0
    assert loaded == [stored] and len(stored) > 2
    assert any(r["name"] == "milk" for r in _lines(capsys.readouterr().out))
