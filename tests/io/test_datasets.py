"""Walking training datasets: object folders, Washington category/instance folders, skipped files."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from kinrec.errors import InputError
from kinrec.frame import Frame, Intrinsics
from kinrec.io.datasets import ViewSource, iter_view_sources, read_object_meta
from kinrec.io.pcd import write_pcd
from kinrec.io.rgbd import write_rgbd

DESCRIPTOR = ("VERSION .7\nFIELDS vfh\nSIZE 4\nTYPE F\nCOUNT 3\nWIDTH 1\nHEIGHT 1\nPOINTS 1\nDATA ascii\n"
              "1 2 3\n")


def _cloud(n: int = 20, seed: int = 0) -> Frame:
    rng = np.random.default_rng(seed)
    return Frame(points=rng.uniform(0.5, 1.5, size=(n, 3)))


def _organised(seed: int = 0) -> Frame:
    rng = np.random.default_rng(seed)
    h, w = 6, 8
    z = rng.uniform(0.5, 1.5, size=h * w)
    pts = np.zeros((h * w, 3))
    pts[:, 2] = z
    return Frame(points=pts, colors=rng.integers(0, 256, (h * w, 3), dtype=np.uint8), shape=(h, w),
                 intrinsics=Intrinsics(10, 10, 3.5, 2.5, w, h))


def _washington_view(folder: Path, stem: str) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(folder / f"{stem}_crop.png"), np.full((4, 5, 3), 100, np.uint8))
    cv2.imwrite(str(folder / f"{stem}_depthcrop.png"), np.full((4, 5), 800, np.uint16))
    cv2.imwrite(str(folder / f"{stem}_maskcrop.png"), np.full((4, 5), 255, np.uint8))
    (folder / f"{stem}_loc.txt").write_text("300,200\n")


@pytest.fixture
def object_folders(tmp_path: Path) -> Path:
    root = tmp_path / "objects"
    mug = root / "mug_red"
    mug.mkdir(parents=True)
    for i in (2, 0, 1):
        write_pcd(mug / f"view_{i}.pcd", _cloud(seed=i))
    (mug / "view_0_vfh.pcd").write_text(DESCRIPTOR)
    (mug / "object.json").write_text(json.dumps({"category": "mug", "color": "red", "meta": {"h": 0.1}}))
    (mug / "notes.txt").write_text("ignored")
    box = root / "box_1"
    box.mkdir()
    for i in (1, 0):
        write_rgbd(box / f"f{i}", _organised(seed=i))
    cv2.imwrite(str(box / "lonely_rgb.png"), np.zeros((4, 4, 3), np.uint8))  # no depth partner
    return root


def test_object_folder_layout(object_folders):
    sources = iter_view_sources(object_folders)
    assert [(s.name, s.category, s.color, s.kind, s.index, s.path.name) for s in sources] == [
        ("box_1", "box_1", None, "rgbd", 0, "f0_rgb.png"),
        ("box_1", "box_1", None, "rgbd", 1, "f1_rgb.png"),
        ("mug_red", "mug", "red", "pcd", 0, "view_0.pcd"),
        ("mug_red", "mug", "red", "pcd", 1, "view_1.pcd"),
        ("mug_red", "mug", "red", "pcd", 2, "view_2.pcd"),
    ]
    assert sources[2].meta == {"h": 0.1}
    skipped = {s.path.name: s.reason for s in sources.skipped}
    assert set(skipped) == {"view_0_vfh.pcd", "lonely_rgb.png"}
    assert "not a point cloud" in skipped["view_0_vfh.pcd"]
    assert "lonely_depth.png" in skipped["lonely_rgb.png"]
    # Every listed view loads.
    for source in sources:
        assert len(source.load(drop_nan=True)) > 0


def test_dataset_dir_may_be_one_object_folder(object_folders):
    sources = iter_view_sources(object_folders / "mug_red")
    assert {s.name for s in sources} == {"mug_red"} and len(sources) == 3
    assert isinstance(sources[0], ViewSource)


def test_washington_layout(tmp_path):
    root = tmp_path / "rgbd-dataset"
    for category, instance, stems in [("apple", "apple_1", ["apple_1_1_2", "apple_1_1_1"]),
                                      ("bowl", "bowl_2", ["bowl_2_1_1"])]:
        for stem in stems:
            _washington_view(root / category / instance, stem)
    (root / "apple" / "apple_1" / "apple_1_1_3_crop.png").write_bytes(b"")  # partners missing
    sources = iter_view_sources(root)
    assert [(s.category, s.name, s.path.name, s.kind) for s in sources] == [
        ("apple", "apple_1", "apple_1_1_1_crop.png", "washington"),
        ("apple", "apple_1", "apple_1_1_2_crop.png", "washington"),
        ("bowl", "bowl_2", "bowl_2_1_1_crop.png", "washington"),
    ]
    assert [s.path.name for s in sources.skipped] == ["apple_1_1_3_crop.png"]
    assert len(sources[0].load()) == 20
    # A category folder given directly still names the category.
    direct = iter_view_sources(root / "apple")
    assert {(s.category, s.name) for s in direct} == {("apple", "apple_1")}


def test_vfh_views(data_dir):
    root = data_dir / "vfh_views"
    sources = iter_view_sources(root)
    objects = sorted(p.name for p in root.iterdir() if p.is_dir())
    assert sorted({s.name for s in sources}) == objects
    for name in objects:
        views = [s.path.name for s in sources if s.name == name]
        assert views == sorted(p.name for p in (root / name).glob("*_nxyz.pcd"))
    assert len(sources.skipped) == len(list(root.glob("*/*_vfh.pcd")))
    assert all(s.path.name.endswith("_vfh.pcd") for s in sources.skipped)


def test_bad_meta_file(object_folders):
    (object_folders / "mug_red" / "object.json").write_text("{oops")
    with pytest.raises(InputError, match="object.json"):
        iter_view_sources(object_folders)
    (object_folders / "mug_red" / "object.json").write_text(json.dumps({"category": 5}))
    with pytest.raises(InputError, match="category"):
        read_object_meta(object_folders / "mug_red")


def test_meta_json_alternative_name(tmp_path):
    folder = tmp_path / "thing"
    folder.mkdir()
    write_pcd(folder / "a.pcd", _cloud())
    (folder / "meta.json").write_text(json.dumps({"category": "bottle"}))
    assert iter_view_sources(tmp_path)[0].category == "bottle"


def test_no_views_and_not_a_folder(tmp_path):
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputError, match="no object views"):
        iter_view_sources(tmp_path)
    with pytest.raises(InputError, match="absent"):
        iter_view_sources(tmp_path / "absent")
    only_descriptors = tmp_path / "d" / "obj"
    only_descriptors.mkdir(parents=True)
    (only_descriptors / "x_vfh.pcd").write_text(DESCRIPTOR)
    with pytest.raises(InputError, match="1 file skipped.*x_vfh.pcd.*not a point cloud"):
        iter_view_sources(tmp_path / "d")


def test_rgb_depth_folders_belong_to_their_object_and_stray_root_files(tmp_path):
    obj = tmp_path / "ds" / "cup"
    (obj / "rgb").mkdir(parents=True)
    (obj / "depth").mkdir()
    for i in range(2):
        cv2.imwrite(str(obj / "rgb" / f"{i:04d}.png"), np.full((4, 5, 3), 50, np.uint8))
        cv2.imwrite(str(obj / "depth" / f"{i:04d}.png"), np.full((4, 5), 700, np.uint16))
    cv2.imwrite(str(tmp_path / "ds" / "overview.png"), np.zeros((3, 3, 3), np.uint8))
    sources = iter_view_sources(tmp_path / "ds")
    assert [(s.name, s.path.relative_to(obj).as_posix()) for s in sources] == [
        ("cup", "rgb/0000.png"), ("cup", "rgb/0001.png")]
    assert [s.path.name for s in sources.skipped] == ["overview.png"]
    direct = iter_view_sources(obj)  # the object folder itself
    assert [s.name for s in direct] == ["cup", "cup"]
