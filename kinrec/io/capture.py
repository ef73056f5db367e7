"""Save an OpenNI2 stream (device or ``.oni`` recording) as PCD files and/or RGB-D PNG pairs.

The reader (the caller's thread) only copies each frame out of OpenNI's buffers, so it keeps up
with the sensor; a writer thread turns frames into points and files. OpenNI keeps one frame per
stream, so a reader that fell behind would lose frames: drops are counted from gaps in the depth
frame indices (``CaptureResult.dropped``). The one pause longer than a frame period that Python
itself imposes is a full garbage collection (measured 16-80 ms in the CLI process, holding the
GIL): the objects that exist when capture starts are frozen out of the collector until it ends.

Files, for the ``k``-th frame of the stream (``k`` counts every frame delivered, saved or not)::

    frame_<k:06d>.pcd                                    --format pcd  (kinrec.io.pcd.write_pcd)
    frame_<k:06d>_rgb.png, frame_<k:06d>_depth.png       --format png  (kinrec.io.rgbd.write_rgbd,
    camera.json                                                         depth in mm, 16 bit)
"""

from __future__ import annotations

import queue
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from kinrec.errors import InputError
from kinrec.io.openni import OpenNISource, RawFrame, StreamStopped

CaptureFormat = Literal["pcd", "png", "both"]
FORMATS: tuple[str, ...] = ("pcd", "png", "both")
_QUEUE_FRAMES = 120  # frames buffered for the writer (~4 s at 30 fps; 640x480 raw is ~1.5 MB each)


@dataclass
class CaptureResult:
    """What a capture did: frames delivered / saved, drops, rate, and why it stopped."""

    delivered: int = 0
    saved: int = 0
    dropped: int = 0
    corrupt: int = 0
    """Frames the driver delivered with a buffer too small for their pixels, skipped (a depth one is
    also a drop)."""
    seconds: float = 0.0
    fps: float = 0.0
    files: int = 0
    out: Path | None = None
    recording: Path | None = None
    stopped_by: str = "done"  # done | end of recording | interrupted | error
    first_index: int | None = None
    last_index: int | None = None


def frame_stem(k: int) -> str:
    return f"frame_{k:06d}"


class _Writer:
    """Background writers: RawFrame -> Frame -> files. ``threads`` workers (file names carry the
    frame number, so the order they finish in does not matter; PNG encoding and file writes release
    the GIL, so two workers use both cores of a small machine)."""

    def __init__(self, source: OpenNISource, out: Path, fmt: CaptureFormat, threads: int = 2) -> None:
        self.source = source
        self.out = out
        self.fmt = fmt
        self.saved = 0
        self.files = 0
        self.error: BaseException | None = None
        self._camera_pending = fmt in ("png", "both")
        self._lock = threading.Lock()
        self._queue: queue.Queue[tuple[int, RawFrame, bool] | None] = queue.Queue(maxsize=_QUEUE_FRAMES)
        self._threads = [threading.Thread(target=self._run, name=f"kinrec-capture-writer-{i}", daemon=True)
                         for i in range(max(1, threads))]
        for t in self._threads:
            t.start()

    def put(self, k: int, raw: RawFrame) -> None:
        if self.error is not None:
            raise self.error
        camera, self._camera_pending = self._camera_pending, False  # camera.json with the first pair
        self._queue.put((k, raw, camera))

    def close(self) -> None:
        for _ in self._threads:
            self._queue.put(None)
        for t in self._threads:
            t.join()

    def _run(self) -> None:
        from kinrec.io.pcd import write_pcd
        from kinrec.io.rgbd import write_rgbd

        while True:
            item = self._queue.get()
            if item is None:
                return
            if self.error is not None:
                continue  # drain after a failure
            k, raw, camera = item
            try:
                frame = self.source.to_frame(raw)
                stem = self.out / frame_stem(k)
                files = 0
                if self.fmt in ("pcd", "both"):
                    write_pcd(stem.with_suffix(".pcd"), frame)
                    files += 1
                if self.fmt in ("png", "both"):
                    write_rgbd(stem, frame, depth_scale=frame.meta.get("depth_scale", 0.001),
                               camera_file=camera)
                    files += 2 + int(camera)
                with self._lock:
                    self.saved += 1
                    self.files += files
            except BaseException as exc:  # reported to the reader on its next put / at close
                self.error = exc


class StopRequest:
    """Asks a running ``capture`` of ``source`` to end between two frames; call it from a signal
    handler or another thread (it only sets a flag and ``source.request_stop()``)."""

    def __init__(self, source: OpenNISource) -> None:
        self.source = source
        self.requested = False

    def __call__(self) -> None:
        self.requested = True
        self.source.request_stop()


def capture(source: OpenNISource, out: Path | None, *, frames: int | None = None,
            seconds: float | None = None, every: int = 1, fmt: CaptureFormat = "pcd",
            record: Path | None = None,
            on_frame: Callable[[CaptureResult], None] | None = None,
            stop: StopRequest | None = None) -> CaptureResult:
    """Read frames from an open source and save every ``every``-th one under ``out``.

    Stops after ``frames`` delivered frames, ``seconds`` s, at the end of a recording, when ``stop``
    is called (between two frames) or on ``KeyboardInterrupt`` (both ``stopped_by = "interrupted"``;
    everything already read is still written). Signal handling and GC tuning belong to the caller
    (``kinrec capture``). ``record`` also
    writes the stream to an ``.oni`` file. ``out`` None saves nothing (e.g. only ``record``).
    A stream that stops delivering raises ``StreamStopped`` - after the frames already read are
    written - with the count kept in its message.
    """
    if every < 1:
        raise ValueError("every must be >= 1")
    if fmt not in FORMATS:
        raise ValueError(f"unknown format {fmt!r}; use one of {', '.join(FORMATS)}")
    if out is not None:
        if out.exists() and not out.is_dir():
            raise InputError("not a folder", out)
        out.mkdir(parents=True, exist_ok=True)
        if fmt in ("png", "both") and source.color_mode is None:
            raise InputError("PNG pairs need a colour stream and the device has none; use --format pcd",
                             source.name)
    result = CaptureResult(out=out)
    writer = _Writer(source, out, fmt) if out is not None else None
    t0 = time.perf_counter()
    failure: BaseException | None = None
    try:
        if record is not None:
            result.recording = source.start_recording(record)
        for raw in source.raw_frames(frames, seconds=seconds):
            k = result.delivered
            result.delivered += 1
            if writer is not None and k % every == 0:
                writer.put(k, raw)
            result.dropped = source.stats.dropped
            result.corrupt = source.stats.corrupt
            result.fps = source.stats.fps
            result.first_index = source.stats.first_index
            result.last_index = source.stats.last_index
            if on_frame is not None:
                result.saved = writer.saved if writer else 0
                on_frame(result)
        if stop is not None and stop.requested:
            result.stopped_by = "interrupted"
        elif source.oni is not None and (frames is None or result.delivered < frames) and seconds is None:
            result.stopped_by = "end of recording"
    except KeyboardInterrupt:
        result.stopped_by = "interrupted"
    except BaseException as exc:
        result.stopped_by = "error"
        failure = exc
    finally:
        result.seconds = time.perf_counter() - t0
        if record is not None:
            try:
                source.stop_recording()
            except Exception as exc:  # keep the first failure
                failure = failure or exc
        if writer is not None:
            writer.close()
            result.saved, result.files = writer.saved, writer.files
            if writer.error is not None and failure is None:
                failure = writer.error
    if failure is not None:
        if isinstance(failure, StreamStopped):
            kept = f"; kept {result.saved} frames in {out}" if out is not None else ""
            raise StreamStopped(failure.message + kept, failure.path) from None
        raise failure
    return result
