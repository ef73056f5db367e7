"""RGB + depth PNG pairs: finding partners, back-projection, camera files, registration, bad input."""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import cv2
import numpy as np
import pytest

from kinrec.errors import InputError
from kinrec.frame import Frame, Intrinsics
from kinrec.io.rgbd import (
    DefaultIntrinsicsWarning,
    depth_to_points,
    find_rgbd_pair,
    read_camera_file,
    read_rgbd,
    register_depth,
    write_rgbd,
)

H, W = 48, 64
CAM = {"fx": 60.0, "fy": 62.0, "cx": 31.5, "cy": 23.5}


def _images(seed: int = 0, h: int = H, w: int = W) -> tuple[np.ndarray, np.ndarray]:
    """(depth uint16 mm with some zeros, colour RGB uint8)."""
    rng = np.random.default_rng(seed)
    depth = rng.integers(500, 3000, size=(h, w)).astype(np.uint16)
    depth[rng.random((h, w)) < 0.1] = 0
    color = rng.integers(0, 256, size=(h, w, 3), dtype=np.uint8)
    return depth, color


def _write_pair(color_path: Path, depth_path: Path, depth: np.ndarray, color: np.ndarray,
                camera: dict | None = CAM, camera_name: str = "camera.json") -> None:
    color_path.parent.mkdir(parents=True, exist_ok=True)
    depth_path.parent.mkdir(parents=True, exist_ok=True)
    assert cv2.imwrite(str(color_path), cv2.cvtColor(color, cv2.COLOR_RGB2BGR))
    assert cv2.imwrite(str(depth_path), depth)
    if camera is not None:
        (depth_path.parent / camera_name).write_text(json.dumps(camera))


LAYOUTS = {
    "suffix_rgb": ("f01_rgb.png", "f01_depth.png"),
    "dash_color": ("f01-color.png", "f01-depth.png"),
    "washington_scenes": ("f01.png", "f01_depth.png"),
    "folders": ("rgb/f01.png", "depth/f01.png"),
}


@pytest.mark.parametrize("layout", LAYOUTS)
def test_pair_found_from_either_file(tmp_path, layout):
    color_name, depth_name = LAYOUTS[layout]
    depth, color = _images()
    camera_dir_cam = CAM if layout != "folders" else None
    _write_pair(tmp_path / color_name, tmp_path / depth_name, depth, color, camera=camera_dir_cam)
    if layout == "folders":
        (tmp_path / "camera.json").write_text(json.dumps(CAM))  # beside rgb/ and depth/
    from_color = find_rgbd_pair(tmp_path / color_name)
    from_depth = find_rgbd_pair(tmp_path / depth_name)
    assert from_color == from_depth
    assert from_color.color == tmp_path / color_name and from_color.depth == tmp_path / depth_name
    assert from_color.stem == "f01"
    a, b = read_rgbd(tmp_path / color_name), read_rgbd(tmp_path / depth_name)
    np.testing.assert_array_equal(a.points, b.points)
    assert a.intrinsics == Intrinsics(**CAM, width=W, height=H)


def test_back_projection_matches_pinhole_formula(tmp_path):
    depth, color = _images(1)
    _write_pair(tmp_path / "a_rgb.png", tmp_path / "a_depth.png", depth, color)
    frame = read_rgbd(tmp_path / "a_rgb.png")
    assert frame.shape == (H, W) and len(frame) == H * W
    np.testing.assert_array_equal(frame.colors, color.reshape(-1, 3))  # RGB order, not BGR
    pts = frame.image(frame.points)
    assert np.isnan(pts[depth == 0]).all()
    v, u = np.nonzero(depth)
    z = depth[v, u] * 0.001
    np.testing.assert_allclose(pts[v, u, 2], z, rtol=1e-6)
    np.testing.assert_allclose(pts[v, u, 0], (u - CAM["cx"]) * z / CAM["fx"], rtol=1e-5, atol=1e-7)
    np.testing.assert_allclose(pts[v, u, 1], (v - CAM["cy"]) * z / CAM["fy"], rtol=1e-5, atol=1e-7)
    # Projecting the points with the frame's intrinsics lands each on its own pixel.
    uv = frame.intrinsics.project(pts[v, u])
    np.testing.assert_allclose(uv, np.stack([u, v], axis=1), atol=1e-3)
    assert frame.meta["depth_path"] == tmp_path / "a_depth.png"
    assert len(read_rgbd(tmp_path / "a_rgb.png", drop_nan=True)) == np.count_nonzero(depth)


def test_depth_to_points_shapes_and_zero():
    depth = np.array([[0.0, 1.0], [2.0, np.nan]])
    pts = depth_to_points(depth, Intrinsics(1, 1, 0, 0, 2, 2))
    assert pts.shape == (4, 3) and pts.dtype == np.float32
    assert np.isnan(pts[[0, 3]]).all()
    np.testing.assert_allclose(pts[1], [1, 0, 1])
    np.testing.assert_allclose(pts[2], [0, 2, 2])


def test_depth_scale_option_and_camera_file_scale(tmp_path):
    depth, color = _images(2)
    _write_pair(tmp_path / "a_rgb.png", tmp_path / "a_depth.png", depth, color,
                camera={**CAM, "depth_scale": 0.0001})
    from_file = read_rgbd(tmp_path / "a_rgb.png")
    override = read_rgbd(tmp_path / "a_rgb.png", depth_scale=0.001)
    finite = np.isfinite(from_file.points[:, 2])
    np.testing.assert_allclose(override.points[finite] / from_file.points[finite], 10, rtol=1e-5)
    assert from_file.meta["depth_scale"] == 0.0001


@pytest.mark.parametrize("name, content", [
    ("camera_params.json", {"K": [[60.0, 0, 31.5], [0, 62.0, 23.5], [0, 0, 1]]}),
    ("intrinsics.json", {"fx": 60.0, "fy": 62.0, "cx": 31.5, "cy": 23.5, "width": W, "height": H}),
])
def test_other_camera_file_names(tmp_path, name, content):
    depth, color = _images()
    _write_pair(tmp_path / "a_rgb.png", tmp_path / "a_depth.png", depth, color, camera=content,
                camera_name=name)
    assert read_rgbd(tmp_path / "a_rgb.png").intrinsics == Intrinsics(**CAM, width=W, height=H)


def test_camera_json_wins_over_other_names(tmp_path):
    depth, color = _images()
    _write_pair(tmp_path / "a_rgb.png", tmp_path / "a_depth.png", depth, color)
    (tmp_path / "intrinsics.json").write_text(json.dumps({"fx": 1.0, "fy": 1.0, "cx": 0, "cy": 0}))
    assert read_rgbd(tmp_path / "a_rgb.png").intrinsics.fx == CAM["fx"]


def test_kinect_defaults_with_warning(tmp_path):
    depth, color = _images(h=480, w=640)
    _write_pair(tmp_path / "a_rgb.png", tmp_path / "a_depth.png", depth, color, camera=None)
    with pytest.warns(DefaultIntrinsicsWarning, match="Kinect v1"):
        frame = read_rgbd(tmp_path / "a_rgb.png")
    assert frame.intrinsics == Intrinsics.kinect_v1()
    small_depth, small_color = _images()
    _write_pair(tmp_path / "s_rgb.png", tmp_path / "s_depth.png", small_depth, small_color, camera=None)
    with pytest.warns(DefaultIntrinsicsWarning):
        small = read_rgbd(tmp_path / "s_rgb.png")
    assert small.intrinsics == Intrinsics().scaled(W, H)


def test_camera_size_differing_from_image_is_rescaled(tmp_path):
    depth, color = _images()
    _write_pair(tmp_path / "a_rgb.png", tmp_path / "a_depth.png", depth, color,
                camera={"fx": 120.0, "fy": 124.0, "cx": 63.5, "cy": 47.5, "width": 2 * W, "height": 2 * H})
    intr = read_rgbd(tmp_path / "a_rgb.png").intrinsics
    assert (intr.width, intr.height) == (W, H)
    np.testing.assert_allclose([intr.fx, intr.fy, intr.cx, intr.cy], [60, 62, 31.5, 23.5])


def test_register_depth_translation_and_zbuffer():
    intr = Intrinsics(50.0, 50.0, 31.5, 23.5, W, H)
    plane = np.full((H, W), 1.0, dtype=np.float32)
    t = np.eye(4)
    t[0, 3] = 0.1  # colour camera sees everything 0.1 m further +x: 5 px to the right at 1 m
    reg = register_depth(plane, intr, intr, t, (H, W))
    assert np.isnan(reg[:, :5]).all()
    np.testing.assert_allclose(reg[:, 5:], 1.0)
    # Identity registration reproduces the depth.
    np.testing.assert_allclose(register_depth(plane, intr, intr, np.eye(4), (H, W)), plane)
    # Two depth pixels landing on one colour pixel: the nearer wins.
    two = np.full((1, 2), np.nan, dtype=np.float32)
    two[0, 0], two[0, 1] = 2.0, 1.0
    one_px = Intrinsics(1.0, 1.0, 0.0, 0.0, 2, 1)
    squash = Intrinsics(1e-6, 1e-6, 0.0, 0.0, 1, 1)
    assert register_depth(two, one_px, squash, np.eye(4), (1, 1))[0, 0] == pytest.approx(1.0)


def test_read_with_depth_to_color(tmp_path):
    depth, color = _images(4)
    big_color = cv2.resize(color, (2 * W, 2 * H), interpolation=cv2.INTER_NEAREST)
    t = np.eye(4)
    t[0, 3] = 0.025
    camera = {**CAM, "depth_to_color": t.tolist(),
              "color": {"fx": 120.0, "fy": 124.0, "cx": 63.5, "cy": 47.5}}
    _write_pair(tmp_path / "a_rgb.png", tmp_path / "a_depth.png", depth, big_color, camera=camera)
    frame = read_rgbd(tmp_path / "a_rgb.png")
    assert frame.shape == (2 * H, 2 * W)  # on the colour grid
    assert frame.intrinsics == Intrinsics(120.0, 124.0, 63.5, 47.5, 2 * W, 2 * H)
    finite = np.isfinite(frame.points[:, 2])
    assert finite.any()
    # Every registered point projects onto its own colour pixel.
    idx = np.flatnonzero(finite)
    uv = frame.intrinsics.project(frame.points[idx])
    np.testing.assert_allclose(uv, np.stack([idx % (2 * W), idx // (2 * W)], axis=1), atol=1e-2)
    # Depth values come from the depth image (z is unchanged by a pure x translation).
    assert set(np.round(frame.points[idx, 2] * 1000).astype(int)) <= set(depth[depth > 0].tolist())


def test_write_rgbd_round_trip(tmp_path):
    depth, color = _images(5)
    _write_pair(tmp_path / "in" / "a_rgb.png", tmp_path / "in" / "a_depth.png", depth, color)
    frame = read_rgbd(tmp_path / "in" / "a_rgb.png")
    (tmp_path / "out").mkdir()
    files = write_rgbd(tmp_path / "out" / "frame_0001", frame)
    assert files.color.name == "frame_0001_rgb.png" and files.depth.name == "frame_0001_depth.png"
    assert files.camera == tmp_path / "out" / "camera.json"
    written = cv2.imread(str(files.depth), cv2.IMREAD_UNCHANGED)
    assert written.dtype == np.uint16
    np.testing.assert_array_equal(written, depth)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # camera.json was written, so no default-intrinsics warning
        back = read_rgbd(files.depth)
    np.testing.assert_allclose(back.points, frame.points, rtol=1e-6, atol=1e-7, equal_nan=True)
    np.testing.assert_array_equal(back.colors, frame.colors)
    assert back.intrinsics == frame.intrinsics
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == [
        "camera.json", "frame_0001_depth.png", "frame_0001_rgb.png"]


def test_write_rgbd_invalid_depths_become_zero(tmp_path):
    z = np.array([[np.nan, -1.0, 0.5], [70.0, 1.2344, 0.0]], dtype=np.float32)
    pts = np.zeros((6, 3), dtype=np.float32)
    pts[:, 2] = z.reshape(-1)
    frame = Frame(points=pts, colors=np.zeros((6, 3), np.uint8), shape=(2, 3),
                  intrinsics=Intrinsics(1, 1, 1, 0.5, 3, 2))
    files = write_rgbd(tmp_path / "x", frame)
    written = cv2.imread(str(files.depth), cv2.IMREAD_UNCHANGED)
    np.testing.assert_array_equal(written, [[0, 0, 500], [0, 1234, 0]])
    with pytest.raises(ValueError):
        write_rgbd(tmp_path / "y", frame.dropna())
    with pytest.raises(ValueError):
        write_rgbd(tmp_path / "y", Frame(points=pts, shape=(2, 3)))


# ----------------------------------------------------------------------------- bad input

def _expect(path: Path, named: Path, *words: str) -> None:
    with pytest.raises(InputError) as info:
        read_rgbd(path)
    text = str(info.value)
    assert named.name in text and "\n" not in text, text
    for word in words:
        assert word in text, text


def test_8bit_depth(tmp_path):
    depth, color = _images()
    _write_pair(tmp_path / "a_rgb.png", tmp_path / "a_depth.png", (depth // 20).astype(np.uint8), color)
    _expect(tmp_path / "a_rgb.png", tmp_path / "a_depth.png", "8-bit")


def test_three_channel_depth(tmp_path):
    depth, color = _images()
    _write_pair(tmp_path / "a_rgb.png", tmp_path / "a_depth.png", np.dstack([depth] * 3), color)
    _expect(tmp_path / "a_rgb.png", tmp_path / "a_depth.png", "3 channels")


def test_size_mismatch(tmp_path):
    depth, _ = _images()
    _, color = _images(h=H // 2, w=W // 2)
    _write_pair(tmp_path / "a_rgb.png", tmp_path / "a_depth.png", depth, color)
    _expect(tmp_path / "a_rgb.png", tmp_path / "a_depth.png", "a_rgb.png", f"{W}x{H}")


@pytest.mark.parametrize("given, other", [("a_rgb.png", "a_depth.png"), ("a_depth.png", "a_rgb.png"),
                                          ("b-color.png", "b-depth.png"), ("c.png", "c_depth.png")])
def test_missing_partner(tmp_path, given, other):
    depth, color = _images()
    image = depth if "depth" in given else color
    cv2.imwrite(str(tmp_path / given), image)
    with pytest.raises(InputError) as info:
        find_rgbd_pair(tmp_path / given)
    assert given in str(info.value) and other in str(info.value)
    _expect(tmp_path / given, tmp_path / given)


@pytest.mark.parametrize("content, words", [
    ("{not json", ("not valid JSON",)),
    (json.dumps({"fx": 1.0, "fy": 1.0}), ("fx, fy, cx, cy",)),
    (json.dumps({**CAM, "fx": "big"}), ("fx",)),
    (json.dumps({**CAM, "fx": -5.0}), ("positive",)),
    (json.dumps({"K": [[1, 2], [3, 4]]}), ("3x3",)),
    (json.dumps({**CAM, "depth_to_color": [[1, 0, 0]]}), ("4x4",)),
    (json.dumps({**CAM, "depth_scale": 0}), ("depth_scale",)),
    (json.dumps([1, 2, 3]), ("JSON object",)),
])
def test_malformed_camera_json(tmp_path, content, words):
    depth, color = _images()
    _write_pair(tmp_path / "a_rgb.png", tmp_path / "a_depth.png", depth, color, camera=None)
    (tmp_path / "camera.json").write_text(content)
    _expect(tmp_path / "a_rgb.png", tmp_path / "camera.json", *words)
    with pytest.raises(InputError):
        read_camera_file(tmp_path / "camera.json")


def test_all_zero_depth_and_unreadable_png(tmp_path):
    depth, color = _images()
    _write_pair(tmp_path / "a_rgb.png", tmp_path / "a_depth.png", np.zeros_like(depth), color)
    _expect(tmp_path / "a_rgb.png", tmp_path / "a_depth.png", "no reading")
    (tmp_path / "b_rgb.png").write_bytes(b"not a png at all")
    cv2.imwrite(str(tmp_path / "b_depth.png"), depth)
    _expect(tmp_path / "b_rgb.png", tmp_path / "b_rgb.png", "readable")


def test_not_png(tmp_path):
    (tmp_path / "a.jpg").write_bytes(b"")
    with pytest.raises(InputError, match="a.jpg"):
        find_rgbd_pair(tmp_path / "a.jpg")
    with pytest.raises(InputError, match="not found"):
        find_rgbd_pair(tmp_path / "absent_rgb.png")
