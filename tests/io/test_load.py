"""``kinrec.io.load_frame`` dispatch and ``find_scenes`` folder expansion."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from kinrec.errors import InputError
from kinrec.frame import Frame, Intrinsics
from kinrec.io import NotAPointCloudError, find_scenes, load_frame, write_pcd, write_rgbd

DESCRIPTOR = "VERSION .7\nFIELDS vfh\nSIZE 4\nTYPE F\nWIDTH 1\nHEIGHT 1\nPOINTS 1\nDATA ascii\n1\n"


def _organised(h: int = 4, w: int = 5) -> Frame:
    pts = np.zeros((h * w, 3))
    pts[:, 2] = 1.0
    pts[0] = np.nan
    return Frame(points=pts, colors=np.full((h * w, 3), 7, np.uint8), shape=(h, w),
                 intrinsics=Intrinsics(5, 5, 2, 1.5, w, h))


@pytest.fixture
def scene_folder(tmp_path: Path) -> Path:
    folder = tmp_path / "scenes"
    folder.mkdir()
    write_pcd(folder / "s10.pcd", _organised())
    write_pcd(folder / "s2.pcd", _organised())
    (folder / "s2_vfh.pcd").write_text(DESCRIPTOR)
    write_rgbd(folder / "pair", _organised())
    cv2.imwrite(str(folder / "s2_labels.png"), np.zeros((4, 5), np.uint8))  # not a frame
    (folder / "readme.txt").write_text("x")
    (folder / "rgb").mkdir()
    (folder / "depth").mkdir()
    frame = _organised()
    cv2.imwrite(str(folder / "rgb" / "0001.png"), frame.colors.reshape(4, 5, 3))
    cv2.imwrite(str(folder / "depth" / "0001.png"), np.full((4, 5), 900, np.uint16))
    return folder


def test_find_scenes_one_entry_per_frame(scene_folder):
    names = [p.relative_to(scene_folder).as_posix() for p in find_scenes([scene_folder])]
    assert names == ["rgb/0001.png", "pair_rgb.png", "s10.pcd", "s2.pcd"]


def test_find_scenes_files_kept_in_order_and_deduplicated(scene_folder):
    got = find_scenes([scene_folder / "s2.pcd", scene_folder / "pair_depth.png",
                       scene_folder / "pair_rgb.png", scene_folder / "depth" / "0001.png"])
    assert got == [scene_folder / "s2.pcd", scene_folder / "pair_rgb.png", scene_folder / "rgb" / "0001.png"]
    with pytest.raises(InputError, match="nothing_here"):
        find_scenes([scene_folder / "nothing_here.pcd"])


def test_find_scenes_recursive(tmp_path, scene_folder):
    nested = scene_folder / "more"
    nested.mkdir()
    write_pcd(nested / "a.pcd", _organised())
    assert nested / "a.pcd" not in find_scenes(scene_folder)
    assert find_scenes(scene_folder, recursive=True)[-1] == nested / "a.pcd"


def test_load_frame_dispatch(scene_folder):
    pcd = load_frame(scene_folder / "s2.pcd")
    assert pcd.shape == (4, 5) and np.isnan(pcd.points[0]).all()
    assert len(load_frame(scene_folder / "s2.pcd", drop_nan=True)) == 19
    pair = load_frame(scene_folder / "pair_depth.png")
    assert pair.shape == (4, 5) and pair.source == scene_folder / "pair_rgb.png"
    scaled = load_frame(scene_folder / "pair_rgb.png", depth_scale=0.002)
    np.testing.assert_allclose(np.nanmax(scaled.points[:, 2]), 2 * np.nanmax(pair.points[:, 2]))
    folders = load_frame(scene_folder / "rgb" / "0001.png")  # camera.json of the folder above rgb/
    np.testing.assert_allclose(folders.points[:, 2], 0.9)
    assert folders.intrinsics == _organised().intrinsics


def test_load_frame_errors(scene_folder):
    with pytest.raises(NotAPointCloudError, match="s2_vfh.pcd"):
        load_frame(scene_folder / "s2_vfh.pcd")
    with pytest.raises(InputError, match="readme.txt.*unsupported"):
        load_frame(scene_folder / "readme.txt")
    with pytest.raises(InputError, match="folder"):
        load_frame(scene_folder)
    with pytest.raises(InputError, match="absent.pcd.*not found"):
        load_frame(scene_folder / "absent.pcd")
    with pytest.raises(InputError, match="s2_labels.png"):
        load_frame(scene_folder / "s2_labels.png")  # no s2_labels_depth.png partner
