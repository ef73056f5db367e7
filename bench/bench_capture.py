"""Capture speed on OpenNI2's Dummy device (320x240 depth + RGB, nominally 30 fps).

Measures, with the real runtime: the rate the device delivers at when only read; ``kinrec capture
--device Dummy --frames 100 --out DIR`` (PCD, and PCD + PNG pairs), whose fps must equal the
device's with no dropped frame (drops = gaps in the device's frame indices); and converting a
100-frame ``.oni`` recording (``kinrec capture --oni``, as fast as frames are written).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import write_section  # noqa: E402

from kinrec.frame import Intrinsics  # noqa: E402
from kinrec.io.capture import _Writer  # noqa: E402
from kinrec.io.openni import (  # noqa: E402
    DUMMY_URI,
    OpenNISource,
    OpenNIUnavailable,
    RawFrame,
    raw_to_frame,
    record_oni,
)
from kinrec.io.pcd import write_pcd  # noqa: E402
from kinrec.io.rgbd import write_rgbd  # noqa: E402

FRAMES = 100
REPEATS = 6  # extra `--format both` runs: a drop is rare, so one run says little
VGA_REPEATS = 20
VGA_FRAMES = 60


def _vga_writer_ms(tmpdir: Path) -> dict[str, float]:
    """Per-frame cost of the writer thread's work for a 640x480 Kinect frame (synthetic table scene)."""
    import numpy as np

    rng = np.random.default_rng(0)
    v, u = np.mgrid[0:480, 0:640]
    depth = (900 + 0.6 * v + rng.normal(0, 2, (480, 640))).astype(np.uint16)
    depth[rng.random((480, 640)) < 0.1] = 0  # holes
    # A smooth image with sensor noise (PNG time depends on how well the image compresses).
    shade = np.stack([u * 0.3, v * 0.4, (u + v) * 0.15], axis=2) + rng.normal(0, 3, (480, 640, 3))
    color = np.clip(shade, 0, 255).astype(np.uint8)
    raw = RawFrame(depth, color, 0, 1)
    k = Intrinsics()
    out = {}
    for name, work in (("to_frame", lambda i: raw_to_frame(raw, k)),
                       ("pcd", lambda i: write_pcd(tmpdir / f"v{i}.pcd", raw_to_frame(raw, k))),
                       ("png", lambda i: write_rgbd(tmpdir / f"v{i}", raw_to_frame(raw, k)))):
        times = []
        for i in range(VGA_REPEATS):
            t0 = time.perf_counter()
            work(i)
            times.append(time.perf_counter() - t0)
        out[name] = 1e3 * sorted(times)[len(times) // 2]

    class _Source:  # what the writer needs of an OpenNISource
        def to_frame(self, raw: RawFrame):
            return raw_to_frame(raw, k)

    for fmt in ("pcd", "both"):
        writer = _Writer(_Source(), tmpdir, fmt)  # type: ignore[arg-type]
        t0 = time.perf_counter()
        for i in range(VGA_FRAMES):
            writer.put(i, raw)
        writer.close()
        out[f"fps_{fmt}"] = VGA_FRAMES / (time.perf_counter() - t0)
    return out


def _cli(args: list[str]) -> dict:
    """Run ``kinrec ARGS --json`` as a user would: its own process (fresh OpenNI2 runtime)."""
    exe = Path(sys.executable).with_name("kinrec")
    t0 = time.perf_counter()
    proc = subprocess.run([str(exe), *args, "--json"], capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        sys.exit(f"bench: kinrec {' '.join(args)} exited {proc.returncode}: {proc.stderr.strip()[-300:]}")
    summary = json.loads(proc.stdout.strip().splitlines()[-1])
    summary["wall"] = wall
    return summary


def main() -> None:
    load = os.getloadavg()[0]
    try:
        with OpenNISource(uri=DUMMY_URI) as src:
            t0 = time.perf_counter()
            raws = list(src.raw_frames(FRAMES))
            read_s = time.perf_counter() - t0
            device_fps, device_drops = src.stats.fps, src.stats.dropped
            mode = src.depth_mode
    except OpenNIUnavailable as exc:
        sys.exit(f"bench: needs the OpenNI2 runtime and bindings ({exc.message})")
    stamps = [r.timestamp_us for r in raws]
    stamp_fps = (len(stamps) - 1) / ((stamps[-1] - stamps[0]) / 1e6)

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmpdir = Path(tmp)
        for fmt in ("pcd", "both"):
            s = _cli(["capture", "--device", DUMMY_URI, "--frames", str(FRAMES), "--format", fmt,
                      "--out", str(tmpdir / fmt)])
            rows.append((f"`kinrec capture --device Dummy --frames {FRAMES} --format {fmt}`", s))
        repeats = [_cli(["capture", "--device", DUMMY_URI, "--frames", str(FRAMES), "--format", "both",
                         "--out", str(tmpdir / f"both{i}")]) for i in range(REPEATS)]
        oni = tmpdir / "take.oni"
        n = record_oni(oni, FRAMES)
        s = _cli(["capture", "--oni", str(oni), "--format", "both", "--out", str(tmpdir / "conv")])
        rows.append((f"`kinrec capture --oni take.oni --format both` ({n}-frame recording)", s))
        vga = _vga_writer_ms(tmpdir)

    lines = [
        "## capture (OpenNI2)",
        "",
        f"OpenNI2 Dummy device, {mode}; {FRAMES} frames per run. Drops are gaps in the device's "
        "frame indices. The device itself runs slightly under its nominal 30 fps (its thread sleeps "
        f"33 ms per frame, then makes it). Load average when the run began: {load:.1f} on "
        f"{os.cpu_count()} cores (the Dummy device and the writers share them with whatever else runs).",
        "",
        "| run | frames | saved | dropped | capture fps | wall s |",
        "| --- | ---: | ---: | ---: | ---: | ---: |",
        f"| read only (device rate; timestamps say {stamp_fps:.1f} fps) | {len(raws)} | - | {device_drops} "
        f"| {device_fps:.1f} | {read_s:.2f} |",
    ]
    for label, s in rows:
        lines.append(f"| {label} | {s['delivered']} | {s['saved']} | {s['dropped']} | {s['fps']:.1f} "
                     f"| {s['wall']:.2f} |")
    drops = [r["dropped"] for r in repeats]
    lines += [
        "",
        f"{REPEATS} more runs of `--format both`, {FRAMES} frames each: dropped per run {drops} "
        f"({sum(drops)} of {REPEATS * FRAMES} frames), capture fps {min(r['fps'] for r in repeats):.1f}-"
        f"{max(r['fps'] for r in repeats):.1f}.",
        "",
        "Writer-thread cost per 640x480 frame (a Kinect's default mode; synthetic depth with 10 % holes, "
        f"median of {VGA_REPEATS}): back-projection {vga['to_frame']:.1f} ms, + PCD (binary) "
        f"{vga['pcd']:.1f} ms, + RGB/16-bit depth PNG pair {vga['png']:.1f} ms. The capture's two writer "
        f"threads save {VGA_FRAMES} such frames at {vga['fps_pcd']:.1f} fps as PCD and "
        f"{vga['fps_both']:.1f} fps as PCD + PNG (a sensor gives 30; the reader only copies frames, "
        "and the writer queue holds 120 frames, 4 s, before the reader would wait and drop).",
    ]
    md = "\n".join(lines)
    print(md)
    write_section("capture", md)


if __name__ == "__main__":
    main()
