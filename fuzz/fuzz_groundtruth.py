"""Fuzz the ground-truth reader (``groundtruth.json``): only ``InputError`` may come out."""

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
        from kinrec.io.groundtruth import load_groundtruth
    except ImportError:  # before ground truth moved to kinrec.io
        from kinrec.evaluate.groundtruth import load_groundtruth

SEEDS = {
    "bbox.json": json.dumps({"scenes": {"s1": {"objects": [{"name": "cup_1", "category": "cup",
                                                             "bbox": [10, 20, 30, 40]}]}}}).encode(),
    "labels.json": json.dumps({"label_field": "label", "scenes": {"s1": {"objects": [
        {"name": "box_1", "category": "box", "color": "blue", "label": 3, "visibility": "full",
         "pose": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 1], [0, 0, 0, 1]]}], "unknown": []}}}).encode(),
}
PATH = _harness.pid_file("groundtruth.json")


def one_input(data: bytes) -> None:
    _harness.write(PATH, data)
    try:
        load_groundtruth(PATH)
    except InputError:
        pass


if __name__ == "__main__":
    _harness.run("groundtruth", one_input, SEEDS)
