"""`kinrec capture` end to end on OpenNI2's Dummy device and ONI recordings (real runtime, no mocks)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from kinrec.cli.main import main
from kinrec.io import load_frame
from kinrec.io.capture import StopRequest, capture, frame_stem
from kinrec.io.openni import DUMMY_URI, OpenNISource, OpenNIUnavailable, StreamStopped, runtime_dir
from kinrec.io.pcd import read_pcd


@pytest.fixture(scope="module", autouse=True)
def _openni() -> None:
    try:
        import openni.openni2  # noqa: F401
        runtime_dir()
    except ImportError as exc:
        pytest.skip(f"needs the 'openni' Python bindings (pip install openni): {exc}")
    except OpenNIUnavailable as exc:
        pytest.skip(f"needs the OpenNI2 runtime (apt-get install libopenni2-0): {exc.message}")


def _summary(capsys) -> dict:
    lines = [json.loads(line) for line in capsys.readouterr().out.splitlines() if line.startswith("{")]
    assert lines, "no JSON summary printed"
    return lines[-1]


def test_capture_dummy_to_pcd_and_png(tmp_path, capsys):
    out = tmp_path / "cap"
    rc = main(["capture", "--device", DUMMY_URI, "--frames", "6", "--format", "both", "--out", str(out),
               "--json"])
    assert rc == 0
    summary = _summary(capsys)
    assert summary["delivered"] == 6 and summary["saved"] == 6 and summary["dropped"] == 0
    assert summary["corrupt"] == 0
    pcds = sorted(out.glob("*.pcd"))
    assert [p.stem for p in pcds] == [frame_stem(k) for k in range(6)]
    camera = json.loads((out / "camera.json").read_text())
    assert camera["depth_scale"] == 0.001 and {"fx", "fy", "cx", "cy"} <= set(camera)
    for k in (0, 5):
        cloud = read_pcd(out / f"{frame_stem(k)}.pcd")
        assert cloud.shape == (240, 320) and cloud.colors is not None
        # The PNG pair, read back by kinrec.io's RGB-D reader, holds the same depth and colours.
        pair = load_frame(out / f"{frame_stem(k)}_depth.png")
        assert pair.shape == (240, 320)
        np.testing.assert_array_equal(np.isnan(pair.points[:, 2]), np.isnan(cloud.points[:, 2]))
        valid = np.isfinite(cloud.points[:, 2])
        np.testing.assert_allclose(pair.points[valid, 2], cloud.points[valid, 2], atol=1e-6)
        np.testing.assert_array_equal(pair.colors, cloud.colors)


def test_every_kth_frame_is_saved(tmp_path, capsys):
    out = tmp_path / "every"
    assert main(["capture", "-d", DUMMY_URI, "-n", "7", "--every", "3", "-o", str(out), "--json"]) == 0
    assert _summary(capsys)["saved"] == 3
    assert sorted(p.stem for p in out.glob("*.pcd")) == [frame_stem(k) for k in (0, 3, 6)]


def test_record_then_convert_the_recording(tmp_path, capsys):
    oni = tmp_path / "take.oni"
    live = tmp_path / "live"
    assert main(["capture", "-d", DUMMY_URI, "-n", "8", "--record", str(oni), "-o", str(live),
                 "--json"]) == 0
    assert _summary(capsys)["recording"] == str(oni)
    conv = tmp_path / "conv"
    assert main(["capture", "--oni", str(oni), "-o", str(conv), "--format", "png", "--json"]) == 0
    summary = _summary(capsys)
    assert summary["stopped_by"] == "end of recording" and summary["dropped"] == 0
    n = summary["delivered"]
    # The recorder runs on OpenNI's thread from before the first live frame until the stream stops:
    # nearly all 8 live frames, plus the few that arrive while stopping (more on a loaded machine).
    assert 7 <= n <= 12 and summary["saved"] == n
    assert len(list(conv.glob("*_depth.png"))) == n
    # Converted depth equals a live frame's depth (the recording starts within the live run).
    conv0 = load_frame(conv / f"{frame_stem(0)}_depth.png").points[:, 2]
    lives = [read_pcd(p).points[:, 2] for p in sorted(live.glob("*.pcd"))]
    assert any(np.allclose(conv0, z, equal_nan=True, atol=1e-6) for z in lives)

    skipped = tmp_path / "skipped"
    assert main(["capture", "--oni", str(oni), "--start", "2", "-o", str(skipped), "--json"]) == 0
    assert _summary(capsys)["delivered"] == n - 2


def test_list_shows_dummy_modes(capsys):
    assert main(["capture", "--list"]) == 0
    assert DUMMY_URI in capsys.readouterr().out
    assert main(["capture", "--list", "--device", DUMMY_URI, "--json"]) == 0
    modes = _summary(capsys)["modes"]
    assert modes["depth"] == ["320x240@30 DEPTH_1_MM"] and modes["color"] == ["320x240@30 RGB888"]


def test_bad_device_and_usage_exit_2(tmp_path, capsys):
    assert main(["capture", "--device", "no-such-device", "-o", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert "kinrec: error:" in err and "devices found" in err
    assert main(["capture", "--oni", str(tmp_path / "absent.oni"), "-o", str(tmp_path / "y")]) == 2
    assert "not found" in capsys.readouterr().err
    assert main(["capture", "-d", DUMMY_URI]) == 2  # no --out / --record
    assert main(["capture", "-d", DUMMY_URI, "-o", str(tmp_path / "z"), "--speed", "2"]) == 2  # not --oni
    assert main(["capture", "-d", DUMMY_URI, "-o", str(tmp_path / "z"), "--depth-mode", "big"]) == 2


def test_stream_stopping_keeps_saved_frames(tmp_path):
    out = tmp_path / "stopped"
    with OpenNISource(uri=DUMMY_URI, read_timeout=0.5) as src:
        # The depth stream stops delivering mid-capture (as an unplugged sensor's does). Stopped
        # between two reads, in the reading thread: stopped from another thread it can stop inside
        # OpenNI2's blocking read, which then never returns.
        def unplug_after_three(result) -> None:  # noqa: ANN001
            if result.delivered == 3:
                src._depth.stop()

        with pytest.raises(StreamStopped, match=r"kept (\d+) frames") as info:
            capture(src, out, fmt="pcd", on_frame=unplug_after_three)
    kept = int(info.value.message.rsplit("kept ", 1)[1].split()[0])
    assert kept >= 3
    files = sorted(out.glob("*.pcd"))
    assert len(files) == kept
    assert read_pcd(files[-1]).shape == (240, 320)  # the last file is whole


def test_interrupt_stops_cleanly_and_keeps_frames(tmp_path):
    out = tmp_path / "interrupted"
    seen: list[int] = []

    def on_frame(result) -> None:
        seen.append(result.delivered)
        if result.delivered == 4:
            raise KeyboardInterrupt  # what Ctrl-C raises in the reading thread

    with OpenNISource(uri=DUMMY_URI) as src:
        result = capture(src, out, on_frame=on_frame)
    assert result.stopped_by == "interrupted"
    assert result.saved == 4 == len(list(out.glob("*.pcd")))


def test_drops_are_counted_from_frame_index_gaps(tmp_path):
    # Whether a loaded machine drops a frame is for bench/bench_capture.py; here: drops are counted
    # exactly (every index between the first and last frame is either delivered or dropped).
    with OpenNISource(uri=DUMMY_URI) as src:
        result = capture(src, tmp_path / "rate", frames=30, fmt="both")
    assert result.delivered == result.saved == 30
    assert result.last_index - result.first_index + 1 == result.delivered + result.dropped
    assert result.files == 3 * 30 + 1  # PCD + PNG pair per frame, camera.json once
    assert Path(tmp_path / "rate" / "camera.json").exists()


def test_ctrl_c_stops_the_cli_cleanly(tmp_path):
    """A real SIGINT to a running `kinrec capture`: exit 0, every frame read is saved and whole."""
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "sigint"
    # The handler is set explicitly: a test runner started in the background ignores SIGINT, and
    # children inherit that; a terminal user's kinrec has Python's default handler.
    code = ("import signal, sys; signal.signal(signal.SIGINT, signal.default_int_handler); "
            "from kinrec.cli.main import main; sys.exit(main(sys.argv[1:]))")
    # --seconds bounds the capture: if the test itself is stopped, the child must not fill the disk.
    proc = subprocess.Popen([sys.executable, "-c", code, "capture", "--device", DUMMY_URI, "--out", str(out),
                             "--seconds", "120", "--json"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    try:
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline and len(list(out.glob("*.pcd"))) < 5:
            time.sleep(0.1)
        proc.send_signal(signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, stderr
    summary = json.loads(stdout.strip().splitlines()[-1])
    assert summary["stopped_by"] == "interrupted" and summary["saved"] >= 5
    files = sorted(out.glob("*.pcd"))
    assert len(files) == summary["saved"] == summary["delivered"]
    assert read_pcd(files[-1]).shape == (240, 320)


def test_stop_request_ends_capture_between_frames(tmp_path):
    out = tmp_path / "stopped"
    with OpenNISource(uri=DUMMY_URI) as src:
        stop = StopRequest(src)

        def on_frame(result) -> None:
            if result.delivered == 3:
                stop()  # what the command's Ctrl-C handler does

        result = capture(src, out, on_frame=on_frame, stop=stop)
    assert result.stopped_by == "interrupted" and stop.requested
    # the reader ends at its next check (a frame it had already taken is still handed out and saved)
    assert 3 <= result.delivered <= 5
    assert result.saved == result.delivered == len(list(out.glob("*.pcd")))


def test_streaming_freezes_the_collector_and_takes_ctrl_c(tmp_path):
    # A full collection of the CLI's objects holds the GIL for 16-80 ms (over two frame periods):
    # the command keeps what exists out of the collector while it reads, and gives it back at the end.
    import gc
    import signal

    from kinrec.cli.capture import streaming

    before, handler = gc.get_freeze_count(), signal.getsignal(signal.SIGINT)
    during: list[int] = []
    with OpenNISource(uri=DUMMY_URI) as src:
        stop = StopRequest(src)
        with streaming(stop):
            if handler not in (signal.SIG_IGN, None):
                assert signal.getsignal(signal.SIGINT) is not handler
            result = capture(src, tmp_path, frames=5, stop=stop,
                             on_frame=lambda r: during.append(gc.get_freeze_count()))
    assert result.saved == 5 and len(during) == 5 and not stop.requested
    assert min(during) > before
    assert gc.get_freeze_count() == before and signal.getsignal(signal.SIGINT) is handler

