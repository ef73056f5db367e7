"""``kinrec recognize --device/--oni``: recognition on an OpenNI2 stream with multi-frame voting."""

from __future__ import annotations

import time
from pathlib import Path
from typing import TYPE_CHECKING

from rich.live import Live
from rich.table import Table

from kinrec.cli.console import console, emit_json

if TYPE_CHECKING:
    from kinrec.recognize import Recognizer


def _table(source: str, index: int, fps: float, voted: list, dets: list) -> Table:  # noqa: ANN001
    t = Table(title=f"{source}  frame {index}  {fps:.1f} fps", title_justify="left")
    for col in ("track", "name (voted)", "votes", "this frame", "confidence", "centroid (m)"):
        t.add_column(col)
    for v, d in zip(voted, dets):
        t.add_row(str(v.track_id), v.name or "unknown", f"{v.votes}/{v.seen}", d.name,
                  f"{d.confidence:.2f}", " ".join(f"{c:+.2f}" for c in v.centroid))
    return t


def recognize_stream(recognizer: Recognizer, *, device: str | None, oni: Path | None, frames: int | None,
                     vote: int, json_out: bool) -> int:
    """Recognise every frame of the stream until it ends, ``frames`` frames, or Ctrl-C (the usual
    way a live run ends: streams are closed and the exit code is as usual). Exit code 0 if anything
    was recognised, else 1."""
    from kinrec.io.openni import OpenNISource
    from kinrec.recognize.voting import MultiFrameVote, vote_detections

    voter = MultiFrameVote(window=max(vote, 1))
    n, any_known = 0, False  # frames recognised so far (a Ctrl-C mid-frame does not count it)
    t0 = time.perf_counter()
    with OpenNISource(device, oni=oni) as src, Live(console=console, auto_refresh=False,
                                                    transient=False) as live:
        live_on = not json_out and console.is_terminal
        try:
            for frame in src.frames(frames):
                result = recognizer.recognize(frame)
                dets = result.detections
                voted = vote_detections(voter, dets, frame.points)
                n += 1
                any_known |= any(v.name for v in voted)
                fps = n / max(time.perf_counter() - t0, 1e-9)
                index = frame.frame_index if frame.frame_index is not None else n - 1
                if json_out:
                    emit_json({"frame": index, "timestamp": frame.timestamp, "fps": round(fps, 2),
                               "ms": {k: round(v, 3) for k, v in result.ms.items()},
                               "objects": [{**d.to_json(src.name), "voted_name": v.name or "unknown",
                                            "votes": v.votes, "seen": v.seen, "track": v.track_id}
                                           for d, v in zip(dets, voted)]})
                elif live_on:
                    live.update(_table(src.name, index, fps, voted, dets), refresh=True)
                else:
                    names = (", ".join(f"{v.name or 'unknown'} ({v.votes}/{v.seen})" for v in voted)
                             or "no object")
                    console.print(f"frame {index}: {names}")
        except KeyboardInterrupt:
            pass
    if not json_out:
        console.print(f"{n} frames recognised from {src.name}")
    return 0 if any_known else 1
