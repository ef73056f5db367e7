"""Capture speed on OpenNI2's Dummy device (320x240 depth + RGB, nominally 30 fps).

Measures, with the real runtime: the rate the device delivers at when only read; ``kinrec capture
--device Dummy --frames 100 --out DIR`` (PCD, and PCD + PNG pairs), whose fps must equal the
device's with no dropped frame (drops = gaps in the device's frame indices); and converting a
100-frame ``.oni`` recording (``kinrec capture --oni``, as fast as frames are written).
"""

from __future__ import annotations

import io
import json
import sys
import tempfile
import time
from contextlib import redirect_stdout
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import write_section  # noqa: E402

from kinrec.cli.main import main as kinrec  # noqa: E402
from kinrec.io.openni import DUMMY_URI, OpenNISource, OpenNIUnavailable, record_oni  # noqa: E402

FRAMES = 100


def _cli(args: list[str]) -> dict:
    buf = io.StringIO()
    t0 = time.perf_counter()
    with redirect_stdout(buf):
        rc = kinrec([*args, "--json"])
    wall = time.perf_counter() - t0
    if rc != 0:
        sys.exit(f"bench: kinrec {' '.join(args)} exited {rc}")
    summary = json.loads(buf.getvalue().strip().splitlines()[-1])
    summary["wall"] = wall
    return summary


def main() -> None:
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
        oni = tmpdir / "take.oni"
        n = record_oni(oni, FRAMES)
        s = _cli(["capture", "--oni", str(oni), "--format", "both", "--out", str(tmpdir / "conv")])
        rows.append((f"`kinrec capture --oni take.oni --format both` ({n}-frame recording)", s))

    lines = [
        "## capture (OpenNI2)",
        "",
        f"OpenNI2 Dummy device, {mode}; {FRAMES} frames per run. Drops are gaps in the device's "
        "frame indices. The device itself runs slightly under its nominal 30 fps (its thread sleeps "
        "33 ms per frame, then makes it).",
        "",
        "| run | frames | saved | dropped | capture fps | wall s |",
        "| --- | ---: | ---: | ---: | ---: | ---: |",
        f"| read only (device rate; timestamps say {stamp_fps:.1f} fps) | {len(raws)} | - | {device_drops} "
        f"| {device_fps:.1f} | {read_s:.2f} |",
    ]
    for label, s in rows:
        lines.append(f"| {label} | {s['delivered']} | {s['saved']} | {s['dropped']} | {s['fps']:.1f} "
                     f"| {s['wall']:.2f} |")
    md = "\n".join(lines)
    print(md)
    write_section("capture", md)


if __name__ == "__main__":
    main()
