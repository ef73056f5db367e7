"""Fuzz the camera-file reader (``camera.json``): only ``InputError`` may come out."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import atheris

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _harness  # noqa: E402

with atheris.instrument_imports(include=["kinrec"]):
    from kinrec.errors import InputError
    try:
        from kinrec.io.camera import read_camera_file
    except ImportError:  # before the camera readers moved to their own module
        from kinrec.io.rgbd import read_camera_file

SEEDS = {
    "plain.json": json.dumps({"fx": 525.0, "fy": 525.0, "cx": 319.5, "cy": 239.5, "depth_scale": 0.001}).encode(),
    "k.json": json.dumps({"K": [[525, 0, 319.5], [0, 525, 239.5], [0, 0, 1]], "width": 640, "height": 480}).encode(),
    "registered.json": json.dumps({"depth": {"fx": 570.3, "fy": 570.3, "cx": 320, "cy": 240},
                                   "color": {"fx": 525, "fy": 525, "cx": 319.5, "cy": 239.5},
                                   "depth_to_color": [[1, 0, 0, 0.025], [0, 1, 0, 0], [0, 0, 1, 0],
                                                      [0, 0, 0, 1]]}).encode(),
}
PATH = _harness.pid_file("camera.json")


def one_input(data: bytes) -> None:
    _harness.write(PATH, data)
    try:
        read_camera_file(PATH)
    except InputError:
        pass


if __name__ == "__main__":
    _harness.run("camera", one_input, SEEDS)
