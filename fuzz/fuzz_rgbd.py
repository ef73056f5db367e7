"""Fuzz the RGB-D PNG pair reader (``kinrec.io.rgbd.read_rgbd``): a damaged depth or colour PNG beside a
valid partner and camera file; only ``InputError`` may come out."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import atheris
import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _harness  # noqa: E402

with atheris.instrument_imports(include=["kinrec"]):
    from kinrec.errors import InputError
    from kinrec.io.rgbd import read_rgbd

_rng = np.random.default_rng(0)
_DEPTH = cv2.imencode(".png", (800 + _rng.integers(0, 200, (24, 32))).astype(np.uint16))[1].tobytes()
_COLOUR = cv2.imencode(".png", _rng.integers(0, 256, (24, 32, 3), dtype=np.uint8))[1].tobytes()
SEEDS = {"depth.png": b"d" + _DEPTH, "colour.png": b"c" + _COLOUR}
FOLDER = _harness.SCRATCH / "pair"
FOLDER.mkdir(exist_ok=True)
(FOLDER / "camera.json").write_text(json.dumps({"fx": 26.25, "fy": 26.25, "cx": 15.5, "cy": 11.5}))


def one_input(data: bytes) -> None:
    # The first byte picks the damaged half ('c': colour, else depth); the rest is that PNG.
    colour, depth = (data[1:], _DEPTH) if data[:1] == b"c" else (_COLOUR, data[1:])
    _harness.write(FOLDER / "frame_rgb.png", colour)
    _harness.write(FOLDER / "frame_depth.png", depth)
    try:
        read_rgbd(FOLDER / "frame_rgb.png")
    except InputError:
        pass


if __name__ == "__main__":
    _harness.run("rgbd", one_input, SEEDS)
