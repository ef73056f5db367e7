"""The OpenNI2 frame source: devices and their modes, ``OpenNISource`` (raw frames -> ``Frame``),
recording helpers."""

from __future__ import annotations

import ctypes.util
import math
import re
import threading
import time
from collections import deque
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from kinrec.errors import InputError
from kinrec.frame import Frame, Intrinsics
from kinrec.io.openni._oni import make_oni_playable
from kinrec.io.openni._runtime import (
    DEFAULT_MODE_SIZE,
    DEPTH_SCALE,
    DUMMY_URI,
    DeviceNotFound,
    StreamStopped,
    _acquire_runtime,
    _open_sources,
    _release_runtime,
    _text,
)

_DUMMY_STOP_WAIT = 0.07  # s after stop before destroy: > one 30 fps frame (the Dummy thread's sleep)
_DUMMY_START_WAIT = 0.05  # s after start before stop may be called (the thread sets its run flag)
_RECORDER_DRAIN = 0.1  # s between stopping and destroying a recorder (see stop_recording)
_POLL = 0.1  # s per wait slice, so Ctrl-C is seen promptly


# ----------------------------------------------------------------------------- modes and devices

@dataclass(frozen=True)
class StreamMode:
    """One video mode a sensor offers: size, frame rate and OpenNI pixel format name."""

    width: int
    height: int
    fps: int
    pixel_format: str = ""

    def __str__(self) -> str:
        fmt = f" {self.pixel_format}" if self.pixel_format else ""
        return f"{self.width}x{self.height}@{self.fps}{fmt}"

    @classmethod
    def parse(cls, text: str) -> StreamMode:
        """``"640x480@30"`` or ``"640x480"`` (30 fps)."""
        m = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*(?:@\s*(\d+))?\s*", text)
        if not m:
            raise ValueError(f"not a mode {text!r}: use WIDTHxHEIGHT[@FPS], e.g. 640x480@30")
        return cls(int(m.group(1)), int(m.group(2)), int(m.group(3) or 30))

    def matches(self, other: StreamMode) -> bool:
        return (self.width, self.height, self.fps) == (other.width, other.height, other.fps)


def _format_name(pixel_format: Any) -> str:
    name = repr(pixel_format).rsplit(".", 1)[-1]
    return name.replace("ONI_PIXEL_FORMAT_", "")


def _mode_of(video_mode: Any) -> StreamMode:
    return StreamMode(int(video_mode.resolutionX), int(video_mode.resolutionY), int(video_mode.fps),
                      _format_name(video_mode.pixelFormat))


@dataclass(frozen=True)
class DeviceInfo:
    uri: str
    vendor: str
    name: str
    usb_vendor_id: int = 0
    usb_product_id: int = 0

    def __str__(self) -> str:
        label = " ".join(p for p in (self.vendor, self.name) if p)
        return f"{self.uri} ({label})" if label else self.uri


def _device_info(info: Any) -> DeviceInfo:
    return DeviceInfo(_text(info.uri), _text(info.vendor), _text(info.name),
                      int(info.usbVendorId), int(info.usbProductId))


def list_devices() -> list[DeviceInfo]:
    """The devices OpenNI2 enumerates (USB sensors; ``Dummy`` is not listed: open it by URI)."""
    openni2 = _acquire_runtime()
    try:
        from openni import _openni2 as c_api

        pdevs = ctypes.POINTER(c_api.OniDeviceInfo)()
        count = ctypes.c_int()
        c_api.oniGetDeviceList(ctypes.byref(pdevs), ctypes.byref(count))
        try:
            return [_device_info(pdevs[i]) for i in range(count.value)]
        finally:
            c_api.oniReleaseDeviceList(pdevs)
    finally:
        del openni2
        _release_runtime()


def list_modes(uri: str | None = None, *, oni: str | Path | None = None) -> dict[str, list[StreamMode]]:
    """``{"depth": [...], "color": [...], "ir": [...]}``: the modes each sensor of the device offers."""
    with OpenNISource(uri=uri, oni=oni, start_streams=False) as src:
        return src.available_modes()


# ----------------------------------------------------------------------------- frames

@dataclass
class RawFrame:
    """One depth image (and the colour image paired with it), copied out of OpenNI's buffers."""

    depth: np.ndarray  # (H, W) uint16, units of depth_scale
    color: np.ndarray | None  # (h, w, 3) uint8 RGB
    timestamp_us: int
    frame_index: int
    color_index: int | None = None
    color_offset_us: int | None = None


@dataclass
class CaptureStats:
    """Counts for the frames delivered so far (drops seen as gaps in the depth frame indices)."""

    frames: int = 0
    dropped: int = 0
    corrupt: int = 0
    """Frames skipped because their buffer did not hold their pixels (depth ones count as dropped too)."""
    first_index: int | None = None
    last_index: int | None = None
    started: float = field(default_factory=time.perf_counter)

    def add(self, index: int) -> None:
        if self.last_index is not None and index > self.last_index + 1:
            self.dropped += index - self.last_index - 1
        if self.first_index is None:
            self.first_index = index
            self.started = time.perf_counter()
        self.last_index = index
        self.frames += 1

    @property
    def fps(self) -> float:
        elapsed = time.perf_counter() - self.started
        return (self.frames - 1) / elapsed if self.frames > 1 and elapsed > 0 else 0.0


def frame_pixels(address: int, height: int, width: int, stride: int, data_size: int, dtype: type,
                 channels: int) -> np.ndarray | None:
    """A copy of an OpenNI2 frame's pixels: (H, W) or (H, W, channels) of ``dtype``, rows ``stride``
    bytes apart (0: packed) in ``data_size`` bytes at ``address``.

    None when the buffer cannot hold the pixels (a row longer than the stride, or fewer bytes than
    the rows need): a driver's glitch, seen once as a 2-byte-per-pixel frame on a loaded machine's
    RGB stream. Nothing is read past ``data_size``.
    """
    row_bytes = width * channels * np.dtype(dtype).itemsize
    stride = stride or row_bytes
    if height <= 0 or width <= 0 or not address or stride < row_bytes or data_size < stride * (height - 1) + row_bytes:
        return None
    raw = np.frombuffer((ctypes.c_uint8 * (stride * (height - 1) + row_bytes)).from_address(address), np.uint8)
    rows = np.lib.stride_tricks.as_strided(raw, (height, row_bytes), (stride, 1), writeable=False)
    image = rows.copy().view(dtype)  # a copy: the driver reuses the buffer once the frame is closed
    return image.reshape((height, width) if channels == 1 else (height, width, channels))


def intrinsics_from_fov(width: int, height: int, hfov: float, vfov: float) -> Intrinsics:
    """Pinhole intrinsics of a stream from its fields of view (radians): f = (size / 2) / tan(fov / 2).

    The principal point is the image centre in PCL's pixel convention ((W - 1) / 2, (H - 1) / 2),
    as the Kinect defaults (319.5, 239.5) are.
    """
    fx = (width / 2.0) / math.tan(hfov / 2.0)
    fy = (height / 2.0) / math.tan(vfov / 2.0)
    return Intrinsics(fx, fy, (width - 1) / 2.0, (height - 1) / 2.0, width, height)


def raw_to_frame(raw: RawFrame, intrinsics: Intrinsics, *, depth_scale: float = DEPTH_SCALE,
                 source: str | None = None) -> Frame:
    """Back-project an OpenNI depth image (+ colour) into an organised ``Frame``.

    raw.depth: (H, W) uint16, ``depth_scale`` metres per unit, 0 = no reading; raw.color: (h, w, 3)
    uint8 RGB or None (resized to H x W if its size differs). intrinsics: the depth image's camera
    (the colour camera's when the depth is registered).
    Returns points (H*W, 3) float32 metres, row-major, NaN rows where depth is 0 (x = (u - cx) z / fx,
    y = (v - cy) z / fy); colours (H*W, 3) uint8; timestamp in seconds; the device's frame index.
    """
    h, w = raw.depth.shape
    points = intrinsics.backproject(raw.depth.astype(np.float32) * np.float32(depth_scale))
    colors = None
    if raw.color is not None:
        color = raw.color
        if color.shape[:2] != (h, w):
            import cv2

            color = cv2.resize(color, (w, h), interpolation=cv2.INTER_AREA)
        colors = color.reshape(-1, 3)
    meta: dict[str, Any] = {"depth_scale": depth_scale}
    if raw.color_offset_us is not None:
        meta["color_offset_us"] = raw.color_offset_us
        meta["color_index"] = raw.color_index
    return Frame(points=points.reshape(-1, 3), colors=colors, shape=(h, w), intrinsics=intrinsics,
                 source=source, timestamp=raw.timestamp_us / 1e6, frame_index=raw.frame_index, meta=meta)


class OpenNISource:
    """Depth + colour frames from one OpenNI2 device or ``.oni`` file; a context manager.

    Parameters
    ----------
    uri
        device URI (``Dummy`` for the test device); None with ``oni`` None = the first device found.
    oni
        a recording to play back through OpenNI2's ONI-file driver instead of a device.
    depth_mode, color_mode
        ``StreamMode`` or ``"640x480@30"``. None = 640x480@30 when offered,
        else the sensor's current mode (e.g. 320x240 on Dummy); a mode asked for and not offered
        raises ``InputError`` listing the modes there are.
    color
        open the colour stream too (when the device has one).
    registration
        depth-to-colour registration when the device supports it.
    sync
        depth/colour frame sync when the device supports it.
    mirror
        mirroring (off by default: kinrec works in the camera frame).
    speed
        playback speed for ``oni`` (1.0 = real time, may drop frames a slow reader misses);
        None or <= 0 = as fast as the reader takes frames (no frame lost).
    start
        skip this many frames of the recording first.
    read_timeout
        seconds without a frame before ``StreamStopped`` is raised.
    start_streams
        False opens the device only (``available_modes``, ``list_modes``).
    """

    def __init__(self, uri: str | None = None, *, oni: str | Path | None = None,
                 depth_mode: StreamMode | str | None = None, color_mode: StreamMode | str | None = None,
                 color: bool = True, registration: bool = True, sync: bool = True, mirror: bool = False,
                 speed: float | None = None, start: int = 0, read_timeout: float = 2.0,
                 start_streams: bool = True) -> None:
        if uri is not None and oni is not None:
            raise ValueError("give a device uri or an oni file, not both")
        self.oni = Path(oni) if oni is not None else None
        self.requested_uri = uri
        self.depth_mode_request = StreamMode.parse(depth_mode) if isinstance(depth_mode, str) else depth_mode
        self.color_mode_request = StreamMode.parse(color_mode) if isinstance(color_mode, str) else color_mode
        self.want_color = color
        self.want_registration = registration
        self.want_sync = sync
        self.mirror = mirror
        self.speed = speed
        self.start = max(0, int(start))
        self.read_timeout = read_timeout
        self.start_streams = start_streams
        self.uri: str = ""
        self.device_info: DeviceInfo | None = None
        self.depth_mode: StreamMode | None = None
        self.color_mode: StreamMode | None = None
        self.registration = False
        self.sync = False
        self.intrinsics: Intrinsics | None = None
        self.intrinsics_source = ""
        self.notes: list[str] = []
        self.stats = CaptureStats()
        self.recording: Path | None = None
        self.oni_frames: int | None = None
        self._openni2: Any = None
        self._device: Any = None
        self._depth: Any = None
        self._color: Any = None
        self._recorder: Any = None
        self._started_at: float | None = None
        self._skipped = False
        self._stop = threading.Event()
        self._closed = True

    # -- opening -------------------------------------------------------------------------------

    @property
    def name(self) -> str:
        return str(self.oni) if self.oni is not None else (self.uri or self.requested_uri or "OpenNI2")

    def __enter__(self) -> OpenNISource:
        self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def open(self) -> OpenNISource:
        if not self._closed:
            return self
        self._openni2 = _acquire_runtime()
        self._closed = False
        _open_sources.add(self)
        try:
            self._open_device()
            self._open_streams()
        except BaseException:
            self.close()
            raise
        return self

    def _open_device(self) -> None:
        openni2 = self._openni2
        if self.oni is not None:
            if not self.oni.is_file():
                raise InputError("recording not found", self.oni)
            make_oni_playable(self.oni)
            target: bytes | None = str(self.oni).encode()
        else:
            target = self.requested_uri.encode() if self.requested_uri else None
            if target is None and not list_devices():
                raise DeviceNotFound("no OpenNI2 device found (is the sensor plugged in and its driver "
                                     "installed? `kinrec capture --list` shows what OpenNI2 sees; the "
                                     f"test device opens with --device {DUMMY_URI})")
        try:
            self._device = openni2.Device(target)
        except Exception as exc:
            if self.oni is not None:
                raise InputError(f"OpenNI2 cannot open the recording ({_oni_error(exc)})", self.oni) from None
            found = ", ".join(str(d) for d in list_devices()) or "none"
            raise DeviceNotFound(f"cannot open device {self.requested_uri!r} ({_oni_error(exc)}); "
                                 f"devices found: {found} (plus {DUMMY_URI!r}, the test device)") from None
        self.device_info = _device_info(self._device.get_device_info())
        self.uri = self.device_info.uri
        if self.oni is not None:
            self._device.playback.set_repeat_enabled(False)
            speed = -1.0 if self.speed is None or self.speed <= 0 else float(self.speed)
            self._device.playback.set_speed(speed)

    def available_modes(self) -> dict[str, list[StreamMode]]:
        openni2 = self._openni2
        out: dict[str, list[StreamMode]] = {}
        for key, sensor in (("depth", openni2.SENSOR_DEPTH), ("color", openni2.SENSOR_COLOR),
                            ("ir", openni2.SENSOR_IR)):
            info = self._device.get_sensor_info(sensor)
            if info is not None:
                out[key] = [_mode_of(m) for m in info.videoModes]
        return out

    def _choose_mode(self, stream: Any, kind: str, request: StreamMode | None,
                     formats: tuple[str, ...]) -> Any:
        offered = [m for m in stream.get_sensor_info().videoModes if _format_name(m.pixelFormat) in formats]
        if not offered:
            have = ", ".join(str(_mode_of(m)) for m in stream.get_sensor_info().videoModes)
            raise InputError(f"the {kind} sensor offers no {'/'.join(formats)} mode (offers: {have})",
                             self.name)

        def rank(m: Any) -> int:
            return formats.index(_format_name(m.pixelFormat))

        want = request or StreamMode(*DEFAULT_MODE_SIZE)
        hits = sorted((m for m in offered if _mode_of(m).matches(want)), key=rank)
        if hits:
            chosen = hits[0]
        elif request is not None:
            have = ", ".join(str(_mode_of(m)) for m in offered)
            raise InputError(f"the {kind} sensor has no mode {want.width}x{want.height}@{want.fps} "
                             f"(offers: {have})", self.name)
        else:
            current = stream.get_video_mode()
            chosen = current if _format_name(current.pixelFormat) in formats else sorted(offered, key=rank)[0]
            self.notes.append(f"{kind}: {DEFAULT_MODE_SIZE[0]}x{DEFAULT_MODE_SIZE[1]}@{DEFAULT_MODE_SIZE[2]} "
                              f"not offered, using {_mode_of(chosen)}")
        if self.oni is None and not _mode_of(stream.get_video_mode()).matches(_mode_of(chosen)):
            try:
                stream.set_video_mode(chosen)
            except Exception as exc:
                raise InputError(f"cannot set the {kind} mode {_mode_of(chosen)} ({_oni_error(exc)})",
                                 self.name) from None
        return chosen

    def _open_streams(self) -> None:
        openni2 = self._openni2
        device = self._device
        if not device.has_sensor(openni2.SENSOR_DEPTH):
            raise InputError("the device has no depth sensor", self.name)
        if not self.start_streams:
            return
        self._depth = device.create_depth_stream()
        self.depth_mode = _mode_of(self._choose_mode(self._depth, "depth", self.depth_mode_request,
                                                      ("DEPTH_1_MM", "DEPTH_100_UM")))
        if self.want_color and device.has_sensor(openni2.SENSOR_COLOR):
            self._color = device.create_color_stream()
            self.color_mode = _mode_of(self._choose_mode(self._color, "color", self.color_mode_request,
                                                          ("RGB888",)))
        for stream in (self._depth, self._color):
            if stream is not None and self.oni is None:
                try:
                    stream.set_mirroring_enabled(self.mirror)
                except Exception:
                    pass  # a sensor that cannot mirror is unmirrored
        if self._color is not None and self.want_registration and self.oni is None:
            mode = openni2.IMAGE_REGISTRATION_DEPTH_TO_COLOR
            try:
                if device.is_image_registration_mode_supported(mode):
                    device.set_image_registration_mode(mode)
                    self.registration = True
            except Exception as exc:
                self.notes.append(f"registration not set ({_oni_error(exc)})")
        if self._color is not None and self.want_sync:
            try:
                device.set_depth_color_sync_enabled(True)
                self.sync = bool(device.get_depth_color_sync_enabled())
            except Exception as exc:
                self.notes.append(f"frame sync not set ({_oni_error(exc)})")
        self._set_intrinsics()
        if self.oni is not None:
            try:
                self.oni_frames = int(self._depth.get_number_of_frames())
            except Exception:
                self.oni_frames = None
        self._depth.start()
        if self._color is not None:
            self._color.start()
        self._started_at = time.monotonic()

    def _set_intrinsics(self) -> None:
        assert self.depth_mode is not None
        w, h = self.depth_mode.width, self.depth_mode.height
        # Registered depth lies on the colour camera's grid: its intrinsics are the colour camera's.
        stream = self._color if self.registration and self._color is not None else self._depth
        try:
            hfov, vfov = float(stream.get_horizontal_fov()), float(stream.get_vertical_fov())
            if not (0.1 < hfov < 3.0 and 0.1 < vfov < 3.0):
                raise ValueError("implausible field of view")
            self.intrinsics = intrinsics_from_fov(w, h, hfov, vfov)
            self.intrinsics_source = "color field of view" if stream is self._color else "depth field of view"
        except Exception:
            self.intrinsics = Intrinsics.kinect_v1().scaled(w, h)
            self.intrinsics_source = "Kinect v1 defaults (the stream reports no field of view)"

    # -- reading -------------------------------------------------------------------------------

    def request_stop(self) -> None:
        """Ask ``raw_frames`` to end after the frame in hand (safe from a signal handler or another
        thread; a Ctrl-C handled this way never leaves a frame read but not passed on)."""
        self._stop.set()

    @property
    def stop_requested(self) -> bool:
        return self._stop.is_set()

    def _wait(self, streams: list[Any], since: float | None = None) -> Any:
        """The next stream with a frame; ``StreamStopped`` once ``read_timeout`` s have passed since
        ``since`` (default now: the last depth frame, so a colour stream alone does not keep it alive).
        None once ``request_stop`` was called."""
        deadline = (time.monotonic() if since is None else since) + self.read_timeout
        while True:
            if self._stop.is_set():
                return None
            ready = self._openni2.wait_for_any_stream(streams, _POLL)
            if time.monotonic() >= deadline:
                what = "recording" if self.oni is not None else "device"
                raise StreamStopped(f"no depth frame from the {what} for {self.read_timeout:g} s "
                                    "(unplugged, or the stream stopped)", self.name)
            if ready is not None:
                return ready

    def _read(self, stream: Any, dtype: type, channels: int) -> tuple[np.ndarray, int, int] | None:
        """The next frame of ``stream`` as (image, timestamp us, frame index); None for a corrupt one
        (``frame_pixels``), which is skipped and counted in ``stats.corrupt``."""
        frame = stream.read_frame()
        try:
            image = frame_pixels(frame.data, int(frame.height), int(frame.width), int(frame.stride),
                                 int(frame.dataSize), dtype, channels)
            if image is None:
                self.stats.corrupt += 1
                return None
            return image, int(frame.timestamp), int(frame.frameIndex)
        finally:
            frame.close()

    def _at_end(self, index: int) -> bool:
        return self.oni is not None and self.oni_frames is not None and 0 < self.oni_frames <= index

    def raw_frames(self, n: int | None = None, *, seconds: float | None = None) -> Iterator[RawFrame]:
        """Depth images with their paired colour images, as they arrive.

        Stops after ``n`` frames, ``seconds`` s, or at the end of a recording (whichever is first;
        none = until the caller stops). Pairs each depth image with the colour image nearest in time
        (within one frame period; frame sync makes them equal). Raises ``StreamStopped`` when no
        frame arrives for ``read_timeout`` s; ends early, after the depth images already read, once
        ``request_stop`` is called.
        """
        if self._closed or self._depth is None:
            raise RuntimeError("the source is not open with streams")
        depth_dtype = np.uint16
        streams = [self._depth] + ([self._color] if self._color is not None else [])
        fps = (self.depth_mode.fps if self.depth_mode else 30) or 30
        tolerance = int(1e6 / fps)
        pending: deque[tuple[np.ndarray, int, int]] = deque()
        colors: deque[tuple[np.ndarray, int, int]] = deque(maxlen=3)
        emitted = 0
        t_end = None if seconds is None else time.monotonic() + seconds
        if self.start and not self._skipped:
            self._skip(self.start)

        def pair(depth: tuple[np.ndarray, int, int],
                 color: tuple[np.ndarray, int, int] | None) -> RawFrame:
            if color is None:
                return RawFrame(depth[0], None, depth[1], depth[2])
            return RawFrame(depth[0], color[0], depth[1], depth[2], color[2], color[1] - depth[1])

        finished = False
        last_depth = time.monotonic()
        while not finished:
            if (n is not None and emitted >= n) or (t_end is not None and time.monotonic() >= t_end):
                return
            ready = self._wait(streams, last_depth)
            stopping = ready is None  # stop requested: hand on the depth images already read, then end
            if ready is self._depth:
                if (image := self._read(self._depth, depth_dtype, 1)) is not None:
                    pending.append(image)  # a corrupt one shows as a gap in the indices: a drop
                last_depth = time.monotonic()
            elif ready is not None and (image := self._read(self._color, np.uint8, 3)) is not None:
                colors.append(image)
            at_end = bool(pending) and self._at_end(pending[-1][2])
            if at_end and self._color is not None and not any(
                    abs(c[1] - pending[-1][1]) <= tolerance // 2 for c in colors):
                # The recording's last depth image came first: its colour image may still follow.
                if (self._openni2.wait_for_any_stream([self._color], 0.5) is not None
                        and (image := self._read(self._color, np.uint8, 3)) is not None):
                    colors.append(image)
            while pending:
                depth = pending[0]
                if self._color is None:
                    out = pair(depth, None)
                else:
                    near = min(colors, key=lambda c: abs(c[1] - depth[1]), default=None)
                    if near is not None and abs(near[1] - depth[1]) <= tolerance // 2:
                        out = pair(depth, near)
                    elif (colors and colors[-1][1] > depth[1] + tolerance // 2 or len(pending) > 2 or at_end
                          or stopping):
                        # No closer colour image will come: pair with the nearest there is.
                        out = pair(depth, near)
                    else:
                        break
                pending.popleft()
                self.stats.add(out.frame_index)
                emitted += 1
                yield out
                if (n is not None and emitted >= n) or self._at_end(out.frame_index):
                    finished = True
                    break
            finished |= stopping

    def _skip(self, count: int) -> None:
        self._skipped = True
        seen = 0
        streams = [self._depth] + ([self._color] if self._color is not None else [])
        while seen < count:
            ready = self._wait(streams)
            if ready is None:
                return
            frame = ready.read_frame()
            if ready is self._depth:
                seen += 1
                index = int(frame.frameIndex)
                frame.close()
                if self._at_end(index):
                    raise InputError(f"--start {count}: the recording has only {self.oni_frames} frames",
                                     self.name)
            else:
                frame.close()

    def to_frame(self, raw: RawFrame) -> Frame:
        """An organised ``Frame``: points (H*W, 3) float32 metres (NaN where depth is 0), colours."""
        assert self.intrinsics is not None and self.depth_mode is not None
        scale = DEPTH_SCALE if self.depth_mode.pixel_format != "DEPTH_100_UM" else DEPTH_SCALE / 10
        h, w = raw.depth.shape
        if (w, h) != (self.intrinsics.width, self.intrinsics.height):
            raise InputError(f"frame of {w}x{h} from a {self.depth_mode} stream", self.name)
        frame = raw_to_frame(raw, self.intrinsics, depth_scale=scale, source=self.name)
        frame.meta.update(registered=self.registration, intrinsics_source=self.intrinsics_source)
        return frame

    def frames(self, n: int | None = None, *, seconds: float | None = None) -> Iterator[Frame]:
        """``Frame`` objects (see ``raw_frames`` for when it stops)."""
        for raw in self.raw_frames(n, seconds=seconds):
            yield self.to_frame(raw)

    # -- recording -----------------------------------------------------------------------------

    def start_recording(self, path: str | Path) -> Path:
        """Record the open streams to an ``.oni`` file (OpenNI2's Recorder) until ``stop_recording``."""
        if self._depth is None:
            raise RuntimeError("the source has no open streams")
        path = Path(path)
        if not path.parent.is_dir():
            raise InputError("folder does not exist", path.parent)
        try:
            recorder = self._openni2.Recorder(str(path).encode())
            recorder.attach(self._depth)
            if self._color is not None:
                recorder.attach(self._color)
            recorder.start()
        except Exception as exc:
            raise InputError(f"cannot record ({_oni_error(exc)})", path) from None
        self._recorder = recorder
        self.recording = path
        return path

    def stop_recording(self) -> Path | None:
        """Finish the ``.oni`` file (and make it playable by the ONI-file driver); returns its path."""
        recorder, path = self._recorder, self.recording
        if recorder is None:
            return None
        self._recorder = None
        try:
            recorder.stop()
            # A stream thread already inside the recorder's record() when it stopped must leave it
            # before the recorder is destroyed: destroy detaches the streams under the lock that
            # record() waits for, and the two deadlock.
            time.sleep(_RECORDER_DRAIN)
        finally:
            recorder.close()  # destroying the recorder flushes and finalises the file
        if path is not None and path.exists():
            make_oni_playable(path)
        return path

    # -- closing -------------------------------------------------------------------------------

    def close(self) -> None:
        """Recorder, streams, device, runtime: stopped and released in that order (idempotent)."""
        if self._closed:
            return
        self._closed = True
        _open_sources.discard(self)
        try:
            try:
                self.stop_recording()
            except Exception:
                pass
            streams = [s for s in (self._depth, self._color) if s is not None]
            if streams and self._started_at is not None:
                # Dummy streams crash if stopped before their thread runs or destroyed while it sleeps.
                since = time.monotonic() - self._started_at
                if since < _DUMMY_START_WAIT:
                    time.sleep(_DUMMY_START_WAIT - since)
                for s in streams:
                    try:
                        s.stop()
                    except Exception:
                        pass
                fps = min((m.fps for m in (self.depth_mode, self.color_mode) if m and m.fps), default=30)
                time.sleep(max(_DUMMY_STOP_WAIT, 2.0 / fps))
            for s in streams:
                try:
                    s.close()
                except Exception:
                    pass
            if self._device is not None:
                try:
                    self._device.close()
                except Exception:
                    pass
        finally:
            self._depth = self._color = self._device = None
            self._started_at = None
            _release_runtime()


def _oni_error(exc: BaseException) -> str:
    """OpenNI's own message for an ``OpenNIError`` (else the status name), on one line."""
    args = getattr(exc, "args", ())
    for arg in args:
        if isinstance(arg, bytes) and arg.strip():
            return " ".join(arg.decode(errors="replace").split())
    if args and "OniStatus" in repr(args[0]):
        return repr(args[0]).rsplit(".", 1)[-1]
    return " ".join(str(exc).split()) or type(exc).__name__



# ----------------------------------------------------------------------------- helpers

def record_oni(path: str | Path, n_frames: int, uri: str = DUMMY_URI, **source_args: Any) -> int:
    """Record about ``n_frames`` frames of a device to ``path``; returns the number the file holds.

    The recorder takes frames as the device delivers them, so the file can hold one frame fewer or
    more than asked; the count returned is read back from the file through the ONI-file driver.
    """
    path = Path(path)
    with OpenNISource(uri=uri, **source_args) as src:
        src.start_recording(path)
        for _ in src.raw_frames(n_frames):
            pass
        src.stop_recording()
    return oni_frame_count(path)


def oni_frame_count(path: str | Path) -> int:
    """Depth frames in an ``.oni`` recording (as the ONI-file driver reports it)."""
    with OpenNISource(oni=path, color=False) as src:
        return int(src.oni_frames or 0)
