"""OpenNI2 frame source against the real runtime: the Dummy device and the ONI-file driver.

No mocks: the tests open OpenNI2's ``Dummy`` device (320x240 depth + RGB at 30 fps), record it
with OpenNI2's Recorder and play the file back through the ONI-file driver. They skip, with the
reason, where the runtime or the ``openni`` bindings are missing. Every source is closed through
the context manager, which shuts OpenNI2 down in the order that keeps the process from crashing,
so the tests run in-process.
"""

from __future__ import annotations

import threading
from pathlib import Path

import numpy as np
import pytest

from kinrec.errors import InputError
from kinrec.io.openni import (
    DUMMY_URI,
    DeviceNotFound,
    OpenNISource,
    OpenNIUnavailable,
    StreamMode,
    StreamStopped,
    intrinsics_from_fov,
    list_devices,
    list_modes,
    make_oni_playable,
    oni_frame_count,
    record_oni,
    runtime_dir,
)

DUMMY_SIZE = (240, 320)


@pytest.fixture(scope="session")
def openni_runtime() -> Path:
    """The OpenNI2 runtime directory, or skip saying what is missing."""
    try:
        import openni.openni2  # noqa: F401
    except ImportError as exc:
        pytest.skip(f"needs the 'openni' Python bindings (pip install openni): {exc}")
    try:
        return runtime_dir()
    except OpenNIUnavailable as exc:
        pytest.skip(f"needs the OpenNI2 runtime (apt-get install libopenni2-0): {exc.message}")


@pytest.fixture(scope="session")
def dummy_oni(tmp_path_factory, openni_runtime) -> tuple[Path, list[np.ndarray]]:
    """A short ``.oni`` recording of the Dummy device, and the depth images read live meanwhile.

    Reusable: ``path, live_depths = dummy_oni``.
    """
    path = tmp_path_factory.mktemp("oni") / "dummy.oni"
    live: list[np.ndarray] = []
    with OpenNISource(uri=DUMMY_URI) as src:
        src.start_recording(path)
        for raw in src.raw_frames(12):
            live.append(raw.depth)
        src.stop_recording()
    return path, live


def test_runtime_dir_holds_library_and_drivers(openni_runtime):
    assert (openni_runtime / "libOpenNI2.so").exists()
    drivers = sorted(p.name for p in (openni_runtime / "OpenNI2" / "Drivers").iterdir())
    assert drivers and all(name.endswith(".so.0") for name in drivers)
    assert any("Dummy" in name for name in drivers) or pytest.skip("this runtime has no Dummy driver")


def test_dummy_frames_are_organised_clouds(openni_runtime):
    with OpenNISource(uri=DUMMY_URI) as src:
        raws = list(src.raw_frames(6))
        frames = [src.to_frame(r) for r in raws]
        assert src.stats.dropped == 0
    h, w = DUMMY_SIZE
    for raw, frame in zip(raws, frames):
        assert raw.depth.shape == (h, w) and raw.depth.dtype == np.uint16
        assert frame.shape == (h, w)
        assert frame.points.shape == (h * w, 3) and frame.points.dtype == np.float32
        assert frame.colors is not None
        assert frame.colors.shape == (h * w, 3) and frame.colors.dtype == np.uint8
        assert frame.intrinsics is not None and (frame.intrinsics.width, frame.intrinsics.height) == (w, h)
        depth = raw.depth.reshape(-1)
        # NaN exactly where the sensor had no reading; z in metres elsewhere.
        assert np.array_equal(np.isnan(frame.points[:, 2]), depth == 0)
        valid = depth > 0
        assert valid.any()
        np.testing.assert_allclose(frame.points[valid, 2], depth[valid] * 1e-3, rtol=1e-6)
        np.testing.assert_array_equal(frame.colors.reshape(h, w, 3), raw.color)
    indices = [f.frame_index for f in frames]
    assert indices == list(range(indices[0], indices[0] + len(indices)))
    stamps = [f.timestamp for f in frames]
    assert all(b > a for a, b in zip(stamps, stamps[1:]))


def test_points_back_project_through_the_intrinsics(openni_runtime):
    with OpenNISource(uri=DUMMY_URI) as src:
        raw = next(src.raw_frames(1))
        frame = src.to_frame(raw)
    k = frame.intrinsics
    v, u = np.nonzero(raw.depth)
    pts = frame.image(frame.points)[v, u]
    z = raw.depth[v, u] * 1e-3
    np.testing.assert_allclose(pts[:, 0], (u - k.cx) * z / k.fx, rtol=1e-5, atol=1e-7)
    np.testing.assert_allclose(pts[:, 1], (v - k.cy) * z / k.fy, rtol=1e-5, atol=1e-7)
    # Reprojecting gives the pixel back.
    np.testing.assert_allclose(k.project(pts), np.stack([u, v], axis=1), atol=1e-3)


def test_intrinsics_from_fov_matches_kinect_colour_camera():
    # Kinect v1 colour camera: 62.7 x 48.6 degrees at 640x480 -> f ~ 525 px.
    k = intrinsics_from_fov(640, 480, np.radians(62.7), np.radians(48.6))
    assert 515 < k.fx < 535 and 515 < k.fy < 540
    assert (k.cx, k.cy) == (319.5, 239.5)


def test_modes_are_listed_and_an_absent_mode_is_refused(openni_runtime):
    modes = list_modes(DUMMY_URI)
    assert modes["depth"] and modes["color"]
    assert StreamMode(320, 240, 30).matches(modes["depth"][0])
    with pytest.raises(InputError, match="offers: 320x240@30"):
        with OpenNISource(uri=DUMMY_URI, depth_mode="1280x1024@30"):
            pass


def test_default_mode_falls_back_to_what_dummy_offers(openni_runtime):
    with OpenNISource(uri=DUMMY_URI) as src:
        assert (src.depth_mode.width, src.depth_mode.height) == (320, 240)
        assert any("not offered" in n for n in src.notes)
        assert src.registration is False  # Dummy cannot register; the source says so, no error


def test_unknown_device_lists_what_was_found(openni_runtime):
    with pytest.raises(DeviceNotFound, match="devices found") as info:
        with OpenNISource(uri="no-such-device"):
            pass
    assert "Dummy" in info.value.message
    assert all(d.uri for d in list_devices())  # enumeration itself works (Dummy is never listed)


def test_oni_round_trip_keeps_count_size_and_depth(dummy_oni):
    path, live = dummy_oni
    n = oni_frame_count(path)
    assert 10 <= n <= len(live) + 1
    with OpenNISource(oni=path) as src:
        assert src.oni_frames == n
        raws = list(src.raw_frames())  # stops at the end of the recording
        assert src.stats.dropped == 0
    assert len(raws) == n
    assert [r.frame_index for r in raws] == list(range(1, n + 1))
    assert all(r.depth.shape == DUMMY_SIZE and r.color is not None for r in raws)
    # Pairs kept: each depth image gets the colour image of its own index wherever the file has it (a
    # recorder on a loaded machine may miss a colour image; that depth image then takes the nearest).
    with OpenNISource(oni=path) as src:
        n_color = int(src._color.get_number_of_frames())
        recorded = set()
        for _ in range(n_color):
            frame = src._color.read_frame()
            recorded.add(int(frame.frameIndex))
            frame.close()
    assert len(recorded) == n_color >= n - 2
    assert all(r.color_index == r.frame_index and r.color_offset_us == 0 for r in raws if r.frame_index in recorded)
    # The recording is a run of consecutive live frames, depth values unchanged (the recorder may
    # have taken one frame more after the last one read live).
    first = next(i for i, d in enumerate(live) if np.array_equal(d, raws[0].depth))
    overlap = min(n, len(live) - first)
    assert overlap >= n - 2
    for j in range(overlap):
        np.testing.assert_array_equal(raws[j].depth, live[first + j])


def test_oni_playback_start_skips_frames(dummy_oni):
    path, _ = dummy_oni
    with OpenNISource(oni=path) as src:
        all_raws = list(src.raw_frames())
    with OpenNISource(oni=path, start=4) as src:
        rest = list(src.raw_frames())
    assert [r.frame_index for r in rest] == [r.frame_index for r in all_raws[4:]]
    np.testing.assert_array_equal(rest[0].depth, all_raws[4].depth)
    with pytest.raises(InputError, match="only"):
        with OpenNISource(oni=path, start=len(all_raws)) as src:
            list(src.raw_frames())


def test_real_time_playback_paces_frames(dummy_oni):
    import time

    path, _ = dummy_oni
    with OpenNISource(oni=path, speed=1.0) as src:
        t0 = time.perf_counter()
        raws = list(src.raw_frames(6))
        elapsed = time.perf_counter() - t0
    assert len(raws) == 6
    assert elapsed > 4 / 30  # ~5 frame periods at 30 fps, not as fast as possible


def test_make_oni_playable_is_idempotent(dummy_oni, tmp_path):
    path, _ = dummy_oni
    assert make_oni_playable(path) is False  # record() already fixed it
    with pytest.raises(InputError, match="not an ONI"):
        bad = tmp_path / "bad.oni"
        bad.write_bytes(b"hello world" * 10)
        make_oni_playable(bad)


def test_record_oni_helper(openni_runtime, tmp_path):
    n = record_oni(tmp_path / "helper.oni", 5)
    assert 4 <= n <= 6
    with OpenNISource(oni=tmp_path / "helper.oni") as src:
        assert len(list(src.frames())) == n


def test_stream_that_stops_raises_stream_stopped(openni_runtime):
    with OpenNISource(uri=DUMMY_URI, read_timeout=0.5) as src:
        frames = src.raw_frames()
        next(frames)
        src._depth.stop()  # the depth stream stops delivering; colour goes on
        with pytest.raises(StreamStopped, match="no depth frame"):
            for _ in frames:
                pass


def test_request_stop_ends_the_stream_between_frames(openni_runtime):
    # Ctrl-C in `kinrec capture` goes through request_stop: the generator ends cleanly, every frame
    # it counted was handed out, and a stopped source yields nothing more.
    with OpenNISource(uri=DUMMY_URI) as src:
        got = []
        for raw in src.raw_frames(50):
            got.append(raw)
            if len(got) == 3:
                src.request_stop()
        assert src.stop_requested
        assert 3 <= len(got) < 50
        assert src.stats.frames == len(got)
        assert list(src.raw_frames(5)) == []


def test_missing_recording_is_an_input_error(openni_runtime, tmp_path):
    with pytest.raises(InputError, match="not found"):
        with OpenNISource(oni=tmp_path / "absent.oni"):
            pass


def test_sources_close_from_another_thread_safely(openni_runtime):
    # A source opened and closed in a worker thread (as a GUI or server would) shuts down cleanly.
    errors: list[BaseException] = []

    def work() -> None:
        try:
            with OpenNISource(uri=DUMMY_URI) as src:
                list(src.raw_frames(2))
        except BaseException as exc:  # pragma: no cover - reported below
            errors.append(exc)

    t = threading.Thread(target=work)
    t.start()
    t.join(30)
    assert not errors


def test_frame_pixels_reads_packed_and_padded_rows_and_refuses_a_short_buffer() -> None:
    """``frame_pixels`` (the array behind every OpenNI2 frame read) on buffers laid out as drivers do:
    packed, padded rows, and the glitch once seen under load (an RGB frame with a 2-byte stride)."""
    import ctypes

    from kinrec.io.openni._source import frame_pixels

    rgb = np.arange(4 * 5 * 3, dtype=np.uint8).reshape(4, 5, 3)
    packed = (ctypes.c_uint8 * rgb.size).from_buffer_copy(rgb.tobytes())
    got = frame_pixels(ctypes.addressof(packed), 4, 5, 15, rgb.size, np.uint8, 3)
    assert got is not None and got.shape == (4, 5, 3) and np.array_equal(got, rgb)
    assert np.array_equal(frame_pixels(ctypes.addressof(packed), 4, 5, 0, rgb.size, np.uint8, 3), rgb)
    ctypes.memset(packed, 0, rgb.size)  # the driver reuses its buffer: the pixels must be a copy
    assert np.array_equal(got, rgb)
    packed = (ctypes.c_uint8 * rgb.size).from_buffer_copy(rgb.tobytes())
    # Rows padded to 16 bytes; the last row need not be padded.
    padded = np.zeros((4, 16), np.uint8)
    padded[:, :15] = rgb.reshape(4, 15)
    buf = (ctypes.c_uint8 * (16 * 3 + 15)).from_buffer_copy(padded.tobytes()[:16 * 3 + 15])
    assert np.array_equal(frame_pixels(ctypes.addressof(buf), 4, 5, 16, 16 * 3 + 15, np.uint8, 3), rgb)
    depth = np.arange(20, dtype=np.uint16).reshape(4, 5)
    dbuf = (ctypes.c_uint8 * depth.nbytes).from_buffer_copy(depth.tobytes())
    assert np.array_equal(frame_pixels(ctypes.addressof(dbuf), 4, 5, 10, depth.nbytes, np.uint16, 1), depth)
    # A stride shorter than a row (2 bytes per pixel on the RGB stream), too few bytes, no buffer.
    assert frame_pixels(ctypes.addressof(dbuf), 4, 5, 10, depth.nbytes, np.uint8, 3) is None
    assert frame_pixels(ctypes.addressof(packed), 4, 5, 15, rgb.size - 1, np.uint8, 3) is None
    assert frame_pixels(0, 4, 5, 15, rgb.size, np.uint8, 3) is None
