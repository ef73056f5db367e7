"""Washington RGB-D Object Dataset crops, on synthetic files made in tmp_path (no dataset here)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from kinrec.errors import InputError
from kinrec.io import load_frame
from kinrec.io.washington import (
    WASHINGTON_INTRINSICS,
    find_washington_files,
    read_loc,
    read_washington,
    washington_stem,
)

CH, CW = 30, 40  # crop size
LEFT, TOP = 101, 51  # 1-based, as in *_loc.txt


def _make_view(folder: Path, stem: str = "apple_1_1_1", *, seed: int = 0, loc: str | None = None,
               depth: np.ndarray | None = None, mask: np.ndarray | None = None) -> dict[str, Path]:
    rng = np.random.default_rng(seed)
    folder.mkdir(parents=True, exist_ok=True)
    if depth is None:
        depth = rng.integers(600, 1200, size=(CH, CW)).astype(np.uint16)
        depth[rng.random((CH, CW)) < 0.1] = 0
    if mask is None:
        yy, xx = np.mgrid[:CH, :CW]
        mask = (((yy - CH / 2) ** 2 + (xx - CW / 2) ** 2) < 12 ** 2).astype(np.uint8) * 255
    color = rng.integers(0, 256, size=(CH, CW, 3), dtype=np.uint8)
    files = {
        "crop": folder / f"{stem}_crop.png",
        "depthcrop": folder / f"{stem}_depthcrop.png",
        "maskcrop": folder / f"{stem}_maskcrop.png",
        "loc": folder / f"{stem}_loc.txt",
    }
    assert cv2.imwrite(str(files["crop"]), cv2.cvtColor(color, cv2.COLOR_RGB2BGR))
    assert cv2.imwrite(str(files["depthcrop"]), depth)
    assert cv2.imwrite(str(files["maskcrop"]), mask)
    files["loc"].write_text(loc if loc is not None else f"{LEFT},{TOP}\n")
    return files


def test_back_projection_follows_depth_to_cloud(tmp_path):
    files = _make_view(tmp_path)
    depth = cv2.imread(str(files["depthcrop"]), cv2.IMREAD_UNCHANGED)
    mask = cv2.imread(str(files["maskcrop"]), cv2.IMREAD_GRAYSCALE) > 0
    frame = read_washington(files["crop"])
    keep = mask & (depth > 0)
    assert len(frame) == keep.sum() and frame.shape is None and frame.finite_mask.all()
    rows, cols = np.nonzero(keep)  # row-major, as the frame
    z = depth[rows, cols] / 1000.0
    # depthToCloud.m: xgrid = (1:imw) + (topleft(1)-1) - 320 with 1-based columns.
    np.testing.assert_allclose(frame.points[:, 0], (cols + 1 + LEFT - 1 - 320) * z / 570.3, rtol=1e-5)
    np.testing.assert_allclose(frame.points[:, 1], (rows + 1 + TOP - 1 - 240) * z / 570.3, rtol=1e-5)
    np.testing.assert_allclose(frame.points[:, 2], z, rtol=1e-6)
    np.testing.assert_array_equal(frame.pixels, np.stack([cols + LEFT - 1, rows + TOP - 1], axis=1))
    # The published intrinsics put every point back on its full-image pixel.
    np.testing.assert_allclose(WASHINGTON_INTRINSICS.project(frame.points), frame.pixels, atol=1e-3)
    color = cv2.cvtColor(cv2.imread(str(files["crop"])), cv2.COLOR_BGR2RGB)
    np.testing.assert_array_equal(frame.colors, color[rows, cols])
    assert frame.meta["crop_origin"] == (LEFT, TOP)


@pytest.mark.parametrize("key", ["crop", "depthcrop", "maskcrop", "loc"])
def test_any_of_the_four_files(tmp_path, key):
    files = _make_view(tmp_path)
    assert washington_stem(files[key]) == "apple_1_1_1"
    assert find_washington_files(files[key]).crop == files["crop"]
    np.testing.assert_array_equal(load_frame(files[key]).points, read_washington(files["crop"]).points)


def test_depth_scale(tmp_path):
    files = _make_view(tmp_path)
    a, b = read_washington(files["crop"]), read_washington(files["crop"], depth_scale=0.0001)
    np.testing.assert_allclose(a.points, 10 * b.points, rtol=1e-5)


def test_loc_formats(tmp_path):
    for text in ("101,51\n", "101 51", " 101, 51 \n"):
        (tmp_path / "x_loc.txt").write_text(text)
        assert read_loc(tmp_path / "x_loc.txt") == (101, 51)


# ----------------------------------------------------------------------------- bad input

def _expect(path: Path, named: str, *words: str) -> None:
    with pytest.raises(InputError) as info:
        read_washington(path)
    text = str(info.value)
    assert named in text and "\n" not in text, text
    for word in words:
        assert word in text, text


def test_missing_partner_file(tmp_path):
    files = _make_view(tmp_path)
    files["loc"].unlink()
    _expect(files["crop"], "apple_1_1_1_loc.txt", "missing")
    files = _make_view(tmp_path / "b")
    files["maskcrop"].unlink()
    _expect(files["depthcrop"], "apple_1_1_1_maskcrop.png", "missing")


@pytest.mark.parametrize("loc", ["", "abc,def", "101", "0,5"])
def test_malformed_loc(tmp_path, loc):
    files = _make_view(tmp_path, loc=loc)
    _expect(files["crop"], "apple_1_1_1_loc.txt")


def test_mask_size_mismatch(tmp_path):
    files = _make_view(tmp_path, mask=np.full((CH + 1, CW), 255, np.uint8))
    _expect(files["crop"], "apple_1_1_1_maskcrop.png", f"{CW}x{CH}")


def test_8bit_depthcrop(tmp_path):
    files = _make_view(tmp_path, depth=np.full((CH, CW), 80, np.uint8))
    _expect(files["crop"], "apple_1_1_1_depthcrop.png", "8-bit")


def test_empty_mask(tmp_path):
    files = _make_view(tmp_path, mask=np.zeros((CH, CW), np.uint8))
    _expect(files["crop"], "apple_1_1_1_maskcrop.png", "no masked pixel")


def test_not_a_washington_name(tmp_path):
    assert washington_stem(tmp_path / "scene_rgb.png") is None
    assert washington_stem(tmp_path / "_crop.png") is None
    with pytest.raises(InputError, match="scene_rgb.png"):
        find_washington_files(tmp_path / "scene_rgb.png")
