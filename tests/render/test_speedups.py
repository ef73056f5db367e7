"""The speed-ups keep every output bit for bit: threads rendering views write the same files as one,
the windowed edge search equals the whole-image one, the fast PNG settings decode to the same pixels."""

from __future__ import annotations

import cv2
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from kinrec.frame import Intrinsics
from kinrec.render.models import parametric_model
from kinrec.render.noise import _edge_far_side, _edge_far_side_full
from kinrec.render.output import PNG_COLOR, PNG_MASK
from kinrec.render.views import render_views


def test_threaded_views_write_the_same_files_as_one_thread(tmp_path):
    book = parametric_model("book")
    small = Intrinsics().scaled(320, 240)
    one = render_views(book, tmp_path / "one", views=5, seed=3, intrinsics=small, jobs=1)
    three = render_views(book, tmp_path / "three", views=5, seed=3, intrinsics=small, jobs=3)
    assert one.stems == three.stems and three.wall_seconds > 0
    files = sorted(p.name for p in one.folder.iterdir())
    assert files == sorted(p.name for p in three.folder.iterdir()) and len(files) == 5 * 4 + 2
    for name in files:
        assert (one.folder / name).read_bytes() == (three.folder / name).read_bytes(), name


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(0, 3), st.integers(0, 3), st.integers(0, 3), st.integers(0, 3))
def test_windowed_edge_search_equals_the_whole_image(seed, top, bottom, left, right):
    rng = np.random.default_rng(seed)
    depth = np.zeros((24, 32), np.float32)
    v1, u1 = 24 - bottom, 32 - right
    patch = rng.uniform(0.5, 1.5, (v1 - top, u1 - left)).astype(np.float32)
    patch[rng.random(patch.shape) < 0.3] = 0.0  # holes, some readings on the border (top = 0 ...)
    depth[top:v1, left:u1] = patch
    assert np.array_equal(_edge_far_side(depth, 0.02), _edge_far_side_full(depth, 0.02))


def test_fast_png_settings_are_lossless():
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 256, (48, 64, 3), dtype=np.uint8)
    mask = (rng.random((48, 64)) < 0.5).astype(np.uint8) * 255
    for image, params in ((rgb, PNG_COLOR), (mask, PNG_MASK)):
        ok, encoded = cv2.imencode(".png", image, params)
        assert ok and np.array_equal(cv2.imdecode(encoded, cv2.IMREAD_UNCHANGED), image)


def test_allocator_keeps_freed_memory_on_glibc():
    import platform

    from kinrec.allocator import retain_freed_memory

    assert retain_freed_memory() is (platform.libc_ver()[0] == "glibc")
