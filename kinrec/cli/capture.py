"""Capture frames from an OpenNI2 device (or convert an .oni recording) to PCD files and/or RGB-D PNGs.

Opens the device given by --device (a URI from --list; `Dummy` is OpenNI2's test device), or the
first one found, or plays back --oni FILE. Depth and colour at 640x480@30 when offered (see --list
for the modes; pick others with --depth-mode/--color-mode), registered and synced when supported,
not mirrored. Saves frame_NNNNNN.pcd and/or frame_NNNNNN_rgb.png + frame_NNNNNN_depth.png (16-bit,
mm) with camera.json in --out; --record also writes the stream to an .oni file. Runs until --frames
or --seconds, the end of a recording, or Ctrl-C (which keeps what was saved). Exit 2 when the
device cannot be opened or stops delivering frames (the frames saved so far are kept).
"""

from __future__ import annotations

import contextlib
import gc
import signal
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import typer
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

from kinrec.cli.console import console, emit_json, err_console, note, warn
from kinrec.io.capture import FORMATS, CaptureResult, StopRequest, capture
from kinrec.io.openni import DUMMY_URI, OpenNISource, StreamMode, list_devices, list_modes


@contextlib.contextmanager
def streaming(stop: StopRequest) -> Iterator[None]:
    """The command's settings while a capture streams: Ctrl-C and the garbage collector.

    The first Ctrl-C calls ``stop`` (the reader ends between frames, so a frame is never read and
    then lost half-way); a second one interrupts at once (``KeyboardInterrupt``, which ``capture``
    also ends on, writing what it has). ``gc.freeze()``: later collections skip everything loaded
    so far, since a full collection of the CLI's objects holds the GIL 16-80 ms, over two frame
    periods. Both are undone on leaving.
    """
    def on_sigint(signum: int, frame: object) -> None:
        if stop.requested:
            raise KeyboardInterrupt
        stop()

    previous = _install_sigint(on_sigint)
    gc.freeze()
    try:
        yield
    finally:
        gc.unfreeze()
        if previous is not None:
            signal.signal(signal.SIGINT, previous)


def _install_sigint(handler: Any) -> Any:
    """Install ``handler`` for SIGINT when it can be (main thread) and Ctrl-C is not ignored; the
    previous handler, or None when nothing was installed."""
    if threading.current_thread() is not threading.main_thread():
        return None
    previous = signal.getsignal(signal.SIGINT)
    if previous in (signal.SIG_IGN, None):
        return None
    signal.signal(signal.SIGINT, handler)
    return previous


def _mode(value: str | None, flag: str) -> StreamMode | None:
    if value is None:
        return None
    try:
        return StreamMode.parse(value)
    except ValueError as exc:
        raise typer.BadParameter(str(exc), param_hint=flag) from None


def _print_modes(title: str, modes: dict[str, list[StreamMode]]) -> None:
    console.print(f"[bold]{title}[/bold]")
    for sensor, items in modes.items():
        console.print(f"  {sensor}: " + (", ".join(str(m) for m in items) or "none"))


def _list(device: str | None, oni: Path | None, as_json: bool) -> None:
    if oni is not None or device is not None:
        modes = list_modes(device, oni=oni)
        if as_json:
            emit_json({"device": str(oni or device),
                       "modes": {k: [str(m) for m in v] for k, v in modes.items()}})
        else:
            _print_modes(str(oni or device), modes)
        return
    devices = list_devices()
    if as_json:
        for d in devices:
            emit_json({"uri": d.uri, "vendor": d.vendor, "name": d.name,
                       "modes": {k: [str(m) for m in v] for k, v in list_modes(d.uri).items()}})
        return
    if not devices:
        console.print("No OpenNI2 device found. (A Kinect v1 needs libfreenect's OpenNI2 driver: see "
                      f"the README (With a Kinect). The test device opens with --device {DUMMY_URI}.)")
        return
    for d in devices:
        _print_modes(str(d), list_modes(d.uri))
    console.print(f"[dim]Also available: --device {DUMMY_URI} (OpenNI2's test device, not listed).[/dim]")


def _summary(result: CaptureResult, as_json: bool) -> None:
    record = {"delivered": result.delivered, "saved": result.saved, "files": result.files,
              "dropped": result.dropped, "corrupt": result.corrupt, "fps": round(result.fps, 2),
              "seconds": round(result.seconds, 3),
              "out": str(result.out) if result.out else None,
              "recording": str(result.recording) if result.recording else None,
              "stopped_by": result.stopped_by, "first_index": result.first_index,
              "last_index": result.last_index}
    if as_json:
        emit_json(record)
        return
    where = f" to {result.out}" if result.out else ""
    console.print(f"{result.delivered} frames read at {result.fps:.1f} fps, {result.saved} saved{where}, "
                  f"{result.dropped} dropped ({result.stopped_by})")
    if result.recording:
        console.print(f"recorded {result.recording}")
    if result.dropped:
        warn(f"{result.dropped} frames were dropped (gaps in the device's frame indices)")
    if result.corrupt:
        warn(f"{result.corrupt} frames were skipped: their buffer could not hold their pixels (a driver glitch)")


def command(
    out: Path | None = typer.Option(None, "--out", "-o", help="Folder for the saved frames (created).",
                                    file_okay=False),
    device: str | None = typer.Option(None, "--device", "-d",
                                      help=f"Device URI (see --list; {DUMMY_URI} = test device). "
                                      "Default: the first device found."),
    oni: Path | None = typer.Option(None, "--oni", help="Play back an .oni recording instead of a device.",
                                    dir_okay=False),
    frames: int | None = typer.Option(None, "--frames", "-n", min=1, help="Stop after N frames."),
    seconds: float | None = typer.Option(None, "--seconds", "-s", min=0.0, help="Stop after S seconds."),
    every: int = typer.Option(1, "--every", min=1, help="Save every K-th frame."),
    fmt: str = typer.Option("pcd", "--format", "-f", help="pcd, png (RGB + 16-bit depth) or both."),
    record: Path | None = typer.Option(None, "--record", dir_okay=False,
                                       help="Also record the stream to this .oni file."),
    list_: bool = typer.Option(False, "--list",
                               help="List the devices (or the --device/--oni modes) and exit."),
    depth_mode: str | None = typer.Option(None, "--depth-mode", help="e.g. 640x480@30 (see --list)."),
    color_mode: str | None = typer.Option(None, "--color-mode", help="e.g. 640x480@30 (see --list)."),
    speed: float | None = typer.Option(None, "--speed",
                                       help="Playback speed for --oni (1 = real time). "
                                       "Default: as fast as frames are saved, none lost."),
    start: int = typer.Option(0, "--start", min=0, help="Skip the first N frames of --oni."),
    timeout: float = typer.Option(2.0, "--timeout", min=0.1, help="Seconds without a frame = device lost."),
    as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON Lines."),
) -> None:
    if device is not None and oni is not None:
        raise typer.BadParameter("give --device or --oni, not both", param_hint="--oni")
    if list_:
        _list(device, oni, as_json)
        return
    if fmt not in FORMATS:
        raise typer.BadParameter(f"use one of {', '.join(FORMATS)}", param_hint="--format")
    if frames is not None and seconds is not None:
        raise typer.BadParameter("give --frames or --seconds, not both", param_hint="--seconds")
    if out is None and record is None:
        raise typer.BadParameter("give --out DIR (and/or --record FILE.oni)", param_hint="--out")
    if (speed is not None or start) and oni is None:
        raise typer.BadParameter("--speed and --start are for --oni playback", param_hint="--speed")
    with OpenNISource(uri=device, oni=oni, depth_mode=_mode(depth_mode, "--depth-mode"),
                      color_mode=_mode(color_mode, "--color-mode"), speed=speed, start=start,
                      read_timeout=timeout) as src:
        if not as_json:
            note(f"{src.name}: depth {src.depth_mode}, colour {src.color_mode or 'none'}, registration "
                 f"{'on' if src.registration else 'off'}, sync {'on' if src.sync else 'off'}; "
                 f"intrinsics from {src.intrinsics_source}")
            for line in src.notes:
                note(line)
        total = frames if frames is not None else (src.oni_frames - start if src.oni_frames else None)
        progress = Progress(TextColumn("capturing"), BarColumn(), TextColumn("{task.completed} frames"),
                            TextColumn("[dim]{task.fields[status]}"), TimeElapsedColumn(),
                            console=err_console, transient=True,
                            disable=as_json or not err_console.is_terminal)
        with progress:
            task = progress.add_task("capture", total=total, status="")

            def on_frame(r: CaptureResult) -> None:
                progress.update(task, completed=r.delivered,
                                status=f"{r.fps:.1f} fps, {r.saved} saved, {r.dropped} dropped")

            stop = StopRequest(src)
            with streaming(stop):
                result = capture(src, out, frames=frames, seconds=seconds, every=every,
                                 fmt=fmt,  # type: ignore[arg-type]
                                 record=record, on_frame=on_frame, stop=stop)
    _summary(result, as_json)
