"""Fuzz the PCD reader (``kinrec.io.pcd.read_pcd``): only ``InputError`` may come out."""

from __future__ import annotations

import sys
from pathlib import Path

import atheris

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _harness  # noqa: E402

with atheris.instrument_imports(include=["kinrec"]):
    from kinrec.errors import InputError
    from kinrec.io.pcd import read_pcd

_HEADER = ("# .PCD v0.7\nVERSION 0.7\nFIELDS x y z rgb\nSIZE 4 4 4 4\nTYPE F F F U\nCOUNT 1 1 1 1\n"
           "WIDTH 4\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 4\nDATA {}\n")
SEEDS = {
    "ascii.pcd": (_HEADER.format("ascii") + "0 0 1 255\n0.1 0 1 65280\n0 0.1 1 16711680\n0.1 0.1 1.1 0\n").encode(),
    "binary.pcd": _HEADER.format("binary").encode() + bytes(range(64)),
    "compressed.pcd": _HEADER.format("binary_compressed").encode() + b"\x06\x00\x00\x00\x40\x00\x00\x00"
                      + b"\x1f\x00\xe0\x3f\x00\x00",
    "organised.pcd": _HEADER.replace("WIDTH 4\nHEIGHT 1", "WIDTH 2\nHEIGHT 2").format("ascii").encode()
                     + b"0 0 1 1\nnan nan nan 0\n0 0.1 1 2\n0.1 0.1 1 3\n",
}
PATH = _harness.pid_file("input.pcd")


def one_input(data: bytes) -> None:
    _harness.write(PATH, data)
    try:
        read_pcd(PATH)
        read_pcd(PATH, drop_nan=True)
    except InputError:
        pass


if __name__ == "__main__":
    _harness.run("pcd", one_input, SEEDS)
