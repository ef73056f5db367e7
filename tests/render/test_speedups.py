"""The speed-ups keep every output bit for bit: threads or worker processes rendering views write the
same files as one thread, the windowed edge search equals the whole-image one, the fast PNG settings
decode to the same pixels."""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from kinrec.errors import InputError
from kinrec.frame import Intrinsics
from kinrec.render import views as views_module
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


def _same_files(a: Path, b: Path) -> int:
    files = sorted(p.name for p in a.iterdir())
    assert files == sorted(p.name for p in b.iterdir())
    for name in files:
        assert (a / name).read_bytes() == (b / name).read_bytes(), name
    return len(files)


def _children() -> set[int]:
    """Process ids of this process's live children (Linux /proc)."""
    out = set()
    for task in os.listdir(f"/proc/{os.getpid()}/task"):
        with open(f"/proc/{os.getpid()}/task/{task}/children") as f:
            out |= {int(x) for x in f.read().split()}
    return out


def test_worker_processes_write_the_same_files_as_one_thread(tmp_path, monkeypatch):
    monkeypatch.setattr(views_module, "PROCESS_MIN_VIEWS", 2)  # processes even for a few small views
    can = parametric_model("can")
    small = Intrinsics().scaled(160, 120)
    one = render_views(can, tmp_path / "one", views=12, seed=4, intrinsics=small, jobs=1)
    ticks: list[int] = []
    two = render_views(can, tmp_path / "two", views=12, seed=4, intrinsics=small, jobs=2, progress=ticks.append)
    assert two.stems == one.stems == [f"view_{i:03d}" for i in range(12)]
    assert sum(ticks) == 12 and all(t > 0 for t in ticks)  # every view reported once
    assert _same_files(one.folder, two.folder) == 12 * 4 + 2


@pytest.mark.skipif(not os.path.exists(f"/proc/{os.getpid()}/task"), reason="needs Linux /proc")
def test_a_failing_view_raises_one_error_and_leaves_no_worker_behind(tmp_path, monkeypatch):
    monkeypatch.setattr(views_module, "PROCESS_MIN_VIEWS", 2)
    before = _children()
    blocker = tmp_path / "out" / "can" / "view_000_rgb.png"
    blocker.mkdir(parents=True)  # a folder where the first view's colour image goes: it cannot be written
    with pytest.raises(InputError, match="cannot write file"):
        render_views(parametric_model("can"), tmp_path / "out", views=6, intrinsics=Intrinsics().scaled(160, 120),
                     jobs=2)
    assert _children() <= before
