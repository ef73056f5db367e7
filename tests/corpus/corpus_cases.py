"""A generator of bad and edge inputs for every reader and command of the CLI (issue 14).

``generate(root)`` writes the files under ``root`` and returns one ``Case`` per input: the kinrec
arguments that feed it to the real CLI, the exit code it must give, which text the one error line
must name, and the regular files that must come out byte-for-byte unchanged. The families:

- ``pcd``: a valid ASCII/binary cloud cut after every header line and inside a line, header lies
  (POINTS, WIDTH x HEIGHT, SIZE/TYPE/COUNT, ``COUNT 3`` on ``x``, ``WIDTH 10^30``), binary and
  compressed payloads cut or damaged, random bytes, a FIFO, links to ``/dev/urandom`` and
  ``/dev/zero``, a link loop, a folder named ``*.pcd``, a descriptor-only PCD, an all-NaN cloud;
- ``png``: RGB-D pairs with an 8-bit or 3-channel depth, cut PNGs, mismatched sizes, a
  1 x 200000 depth image, an all-zero depth, a missing partner;
- ``camera`` / ``groundtruth``: JSON nested 100,000 deep, integers of 400 digits, ``1e308``,
  ``NaN``, wrong types, invalid JSON, binary bytes;
- ``config``: ``--config`` a folder, a binary file, ``segment = 5``, invalid TOML, NaN and
  negative values, unknown keys;
- ``option``: ``--radius -1`` / ``nan`` / ``inf``, ``--plane-distance 0`` / ``-1``, a file name
  holding a newline;
- ``db``: model databases with stats stored as a list, a descriptor of the wrong width, a missing
  dataset or attribute, a broken metadata row, a newer schema (for every writing command) and
  random 64-byte corruptions.

Everything is generated from fixed seeds, so a failure names a case that can be rebuilt exactly.
"""

from __future__ import annotations

import json
import os
import struct
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import h5py
import numpy as np

from kinrec.db import DESCRIPTOR_SIZES, ModelDB, ViewRecord

N_POINTS = 200            # points of the base cloud: enough for a descriptor, fast to describe
IMAGE_W, IMAGE_H = 64, 48  # the base RGB-D pair
N_DB_CORRUPTIONS = 30     # random 64-byte corruptions of the model database


@dataclass(frozen=True)
class Case:
    """One input and what the CLI must do with it.

    Attributes:
        id: family/name, e.g. ``pcd/count3-on-x`` (the pytest id).
        argv: arguments to ``kinrec`` (absolute paths).
        codes: accepted exit codes (2: an input or usage error; 0 for edge inputs that are valid).
        names: text the one error line must contain (the file, or the option for usage errors).
        inputs: regular files whose bytes must be unchanged afterwards.
        family: the input family (``pcd``, ``png``, ...).
        same_as: for an exit 0, the case whose stdout this one must equal (a corruption that
            changed nothing stored); None: any output is fine.
        slow: a case that would hang (FIFO, devices) without the fix: run it as a subprocess too.
    """

    id: str
    argv: tuple[str, ...]
    codes: tuple[int, ...] = (2,)
    names: str | None = None
    inputs: tuple[Path, ...] = ()
    family: str = ""
    same_as: str | None = None
    slow: bool = False
    tags: frozenset[str] = field(default_factory=frozenset)


# ----------------------------------------------------------------------------- PCD

def _cloud(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """(N, 3) float32 points on a 10 cm half-sphere 0.8 m away, (N,) uint32 packed colours."""
    d = rng.normal(size=(N_POINTS, 3))
    d[:, 2] = -np.abs(d[:, 2])
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    points = (0.1 * d + [0.0, 0.0, 0.8]).astype(np.float32)
    rgb = rng.integers(0, 256, size=(N_POINTS, 3), dtype=np.uint32)
    packed = (255 << 24) | (rgb[:, 0] << 16) | (rgb[:, 1] << 8) | rgb[:, 2]
    return points, packed.astype(np.uint32)


def _header_lines(fields: str = "x y z rgb", size: str = "4 4 4 4", type_: str = "F F F U",
                  count: str = "1 1 1 1", width: str = str(N_POINTS), height: str = "1",
                  points: str = str(N_POINTS), data: str = "ascii") -> list[str]:
    return ["# .PCD v0.7 - Point Cloud Data file format", "VERSION 0.7", f"FIELDS {fields}",
            f"SIZE {size}", f"TYPE {type_}", f"COUNT {count}", f"WIDTH {width}", f"HEIGHT {height}",
            "VIEWPOINT 0 0 0 1 0 0 0", f"POINTS {points}", f"DATA {data}"]


def _ascii_rows(points: np.ndarray, packed: np.ndarray) -> str:
    return "".join(f"{x:.6f} {y:.6f} {z:.6f} {c}\n" for (x, y, z), c in zip(points, packed))


def _binary_payload(points: np.ndarray, packed: np.ndarray) -> bytes:
    rec = np.empty(len(points), dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("rgb", "<u4")])
    rec["x"], rec["y"], rec["z"], rec["rgb"] = points[:, 0], points[:, 1], points[:, 2], packed
    return rec.tobytes()


def _pcd_cases(root: Path, rng: np.random.Generator) -> list[Case]:
    d = root / "pcd"
    d.mkdir(parents=True)
    points, packed = _cloud(rng)
    rows = _ascii_rows(points, packed)
    header = _header_lines()
    valid = "\n".join(header) + "\n" + rows
    cases: list[Case] = []

    def add(name: str, content: bytes | str, codes: tuple[int, ...] = (2,), argv_extra: tuple[str, ...] = ()
            ) -> None:
        path = d / f"{name}.pcd"
        path.write_bytes(content.encode("latin-1") if isinstance(content, str) else content)
        cases.append(Case(id=f"pcd/{name}", argv=("describe", "--json", str(path), *argv_extra), codes=codes,
                          names=str(path), inputs=(path,), family="pcd"))

    add("valid-ascii", valid, codes=(0,))
    binary = "\n".join(_header_lines(data="binary")) + "\n"
    payload = _binary_payload(points, packed)
    add("valid-binary", binary.encode() + payload, codes=(0,))

    # Cut after every header line, and inside every header line.
    for k in range(len(header) + 1):
        add(f"cut-after-line-{k}", "".join(line + "\n" for line in header[:k]))
        if k < len(header):
            line = header[k]
            add(f"cut-inside-line-{k + 1}", "".join(h + "\n" for h in header[:k]) + line[: max(1, len(line) // 2)])
    add("cut-mid-ascii-data", valid[: len(valid) - len(rows) // 2])
    add("cut-mid-binary-data", binary.encode() + payload[: len(payload) // 2])
    add("cut-binary-no-data", binary.encode())

    # Header lies.
    lies = {
        "points-more-than-rows": _header_lines(points=str(N_POINTS + 100), width=str(N_POINTS + 100)),
        "width-height-mismatch": _header_lines(width="100", height="1"),
        "size-3-entries": _header_lines(size="4 4 4"),
        "type-unknown": _header_lines(type_="F F F Q"),
        "size-3-bytes": _header_lines(size="4 4 3 4"),
        "count-zero": _header_lines(count="1 1 0 1"),
        "count3-on-x": _header_lines(count="3 1 1 1"),
        "width-1e30": _header_lines(width=str(10**30), points=str(10**30)),
        "width-huge-height-huge": _header_lines(width=str(2**40), height=str(2**40), points=str(2**80)),
        "points-negative": _header_lines(points="-5"),
        "width-not-a-number": _header_lines(width="two-hundred"),
        "data-unknown": _header_lines(data="lzma"),
        "repeated-field": _header_lines(fields="x x z rgb"),
        "no-xyz-fields": _header_lines(fields="a b c rgb"),
    }
    for name, lines in lies.items():
        add(f"lie-{name}", "\n".join(lines) + "\n" + rows)
    add("lie-binary-width-1e30", "\n".join(_header_lines(data="binary", width=str(10**30),
                                                         points=str(10**30))).encode() + b"\n" + payload)
    add("lie-binary-count3-on-x", "\n".join(_header_lines(data="binary", count="3 1 1 1")).encode() + b"\n"
        + payload + payload + payload)
    compressed = "\n".join(_header_lines(data="binary_compressed")).encode() + b"\n"
    add("compressed-sizes-lie", compressed + struct.pack("<II", 10, len(payload)) + payload[:10])
    add("compressed-garbage", compressed + struct.pack("<II", 4000, len(payload))
        + rng.integers(0, 256, 4000, dtype=np.uint8).tobytes())
    add("compressed-huge-uncompressed", compressed + struct.pack("<II", 16, 2**32 - 1) + bytes(16))
    add("viewpoint-short", valid.replace("VIEWPOINT 0 0 0 1 0 0 0", "VIEWPOINT 1 2"))
    add("descriptor-only", "\n".join(_header_lines(fields="vfh", size="4", type_="F", count="308", width="1",
                                                   points="1")) + "\n" + " ".join(["0.5"] * 308) + "\n")
    nan_rows = "".join("nan nan nan 0\n" for _ in range(N_POINTS))
    add("all-nan", "\n".join(header) + "\n" + nan_rows)
    add("one-point", "\n".join(_header_lines(width="1", points="1")) + "\n" + rows.splitlines()[0] + "\n")
    add("ascii-letters-in-data", "\n".join(header) + "\n" + rows.replace("0.", "zz", 5))
    add("empty", b"")
    add("random-bytes", rng.integers(0, 256, 4096, dtype=np.uint8).tobytes())
    add("only-comments-100k", ("# comment\n" * 10_000))
    add("nul-bytes", bytes(2048))

    # Things that are not regular files.
    fifo = d / "fifo.pcd"
    os.mkfifo(fifo)
    cases.append(Case(id="pcd/fifo", argv=("describe", "--json", str(fifo)), names=str(fifo), family="pcd",
                      slow=True))
    for name, target in (("urandom", "/dev/urandom"), ("zero", "/dev/zero"), ("null", "/dev/null")):
        link = d / f"link-to-{name}.pcd"
        link.symlink_to(target)
        cases.append(Case(id=f"pcd/link-to-dev-{name}", argv=("describe", "--json", str(link)), names=str(link),
                          family="pcd", slow=True))
    loop = d / "loop.pcd"
    loop.symlink_to(loop)
    cases.append(Case(id="pcd/symlink-loop", argv=("describe", "--json", str(loop)), names=str(loop), family="pcd"))
    folder = d / "folder.pcd"
    folder.mkdir()
    cases.append(Case(id="pcd/folder", argv=("describe", "--json", str(folder)), names=str(folder), family="pcd"))
    return cases


# ----------------------------------------------------------------------------- RGB-D PNG pairs

def _png(image: np.ndarray) -> bytes:
    ok, encoded = cv2.imencode(".png", image)
    assert ok
    return encoded.tobytes()


def _pair_arrays(rng: np.random.Generator, w: int = IMAGE_W, h: int = IMAGE_H) -> tuple[np.ndarray, np.ndarray]:
    """(H, W) uint16 depth in mm (a tilted table 0.8-1.0 m with a 10 cm box on it), (H, W, 3) uint8 BGR."""
    v = np.arange(h, dtype=np.float64)[:, None]
    depth = np.broadcast_to(800 + 200 * v / max(h - 1, 1), (h, w)).copy()
    depth[h // 3: h // 2, w // 3: w // 2] -= 60
    colour = rng.integers(0, 256, size=(h, w, 3), dtype=np.uint8)
    return depth.astype(np.uint16), colour


def _camera(w: int = IMAGE_W, h: int = IMAGE_H) -> dict:
    f = 525.0 * w / 640
    return {"fx": f, "fy": f, "cx": (w - 1) / 2, "cy": (h - 1) / 2, "width": w, "height": h,
            "depth_scale": 0.001}


def _write_pair(folder: Path, depth: bytes, colour: bytes, camera: bytes | None) -> tuple[Path, Path, Path | None]:
    folder.mkdir(parents=True)
    rgb, dep = folder / "frame_rgb.png", folder / "frame_depth.png"
    rgb.write_bytes(colour)
    dep.write_bytes(depth)
    cam = None
    if camera is not None:
        cam = folder / "camera.json"
        cam.write_bytes(camera)
    return rgb, dep, cam


def _png_cases(root: Path, rng: np.random.Generator) -> list[Case]:
    d = root / "png"
    depth, colour = _pair_arrays(rng)
    good_depth, good_colour = _png(depth), _png(colour)
    good_camera = json.dumps(_camera()).encode()
    cases: list[Case] = []

    def add(name: str, depth_bytes: bytes, colour_bytes: bytes, camera: bytes | None = good_camera,
            names: str = "depth", codes: tuple[int, ...] = (2,)) -> None:
        rgb, dep, cam = _write_pair(d / name, depth_bytes, colour_bytes, camera)
        named = {"depth": dep, "colour": rgb, "camera": cam, "folder": d / name}[names]
        inputs = tuple(p for p in (rgb, dep, cam) if p is not None)
        cases.append(Case(id=f"png/{name}", argv=("segment", "--json", str(rgb)), codes=codes, names=str(named),
                          inputs=inputs, family="png"))

    add("valid", good_depth, good_colour, codes=(0,))
    add("depth-8-bit", _png((depth // 8).astype(np.uint8)), good_colour)
    add("depth-3-channel", _png(np.dstack([depth] * 3)), good_colour)
    add("depth-truncated", good_depth[: len(good_depth) // 2], good_colour)
    add("colour-truncated", good_depth, good_colour[: len(good_colour) // 2], names="colour")
    add("depth-empty-file", b"", good_colour)
    add("depth-random-bytes", rng.integers(0, 256, 3000, dtype=np.uint8).tobytes(), good_colour)
    small_depth, small_colour = _pair_arrays(rng, IMAGE_W // 2, IMAGE_H // 2)
    add("sizes-mismatch", good_depth, _png(small_colour))
    add("depth-all-zero", _png(np.zeros_like(depth)), good_colour)
    long_depth, long_colour = _pair_arrays(rng, 200_000, 1)
    long_depth[:] = 900
    # A focal length scaled to such a width (164,062 px, or 0.8 px) is refused by the camera reader.
    add("depth-1x200000", _png(long_depth), _png(long_colour), camera=json.dumps(_camera(200_000, 1)).encode(),
        names="camera", codes=(0, 2))
    add("depth-200000x1", _png(long_depth.T.copy()), _png(long_colour.transpose(1, 0, 2).copy()),
        camera=json.dumps(_camera(1, 200_000)).encode(), names="camera", codes=(0, 2))
    # A depth image without its colour half: named by the file given.
    lone = d / "lone"
    lone.mkdir(parents=True)
    (lone / "frame_depth.png").write_bytes(good_depth)
    cases.append(Case(id="png/missing-colour", argv=("segment", "--json", str(lone / "frame_depth.png")),
                      names=str(lone / "frame_depth.png"), inputs=(lone / "frame_depth.png",), family="png"))
    return cases


def _camera_cases(root: Path, rng: np.random.Generator) -> list[Case]:
    d = root / "camera"
    depth, colour = _pair_arrays(rng)
    good_depth, good_colour = _png(depth), _png(colour)
    cam = _camera()
    deep = "[" * 100_000 + "]" * 100_000
    bodies: dict[str, str | bytes] = {
        "nested-100000-deep": deep,
        "nested-100000-deep-in-fx": json.dumps(cam).replace(f'"fx": {cam["fx"]}', f'"fx": {deep}'),
        "int-400-digits-fx": json.dumps(cam).replace(f'"fx": {cam["fx"]}', '"fx": 1' + "0" * 400),
        "int-400-digits-width": json.dumps(cam).replace('"width": 64', '"width": 1' + "0" * 400),
        "fx-1e308": json.dumps(cam | {"fx": 1e308, "fy": 1e308}),
        "cx-1e308": json.dumps(cam | {"cx": 1e308}),
        "fx-nan": json.dumps(cam).replace(f'"fx": {cam["fx"]}', '"fx": NaN'),
        "fx-infinity": json.dumps(cam).replace(f'"fx": {cam["fx"]}', '"fx": Infinity'),
        "fx-1e400": json.dumps(cam).replace(f'"fx": {cam["fx"]}', '"fx": 1e400'),
        "fx-string": json.dumps(cam | {"fx": "525"}),
        "fx-negative": json.dumps(cam | {"fx": -525.0}),
        "depth-scale-zero": json.dumps(cam | {"depth_scale": 0}),
        "depth-scale-1e308": json.dumps(cam | {"depth_scale": 1e308}),
        "k-2x2": json.dumps({"K": [[1, 0], [0, 1]]}),
        "depth-to-color-1e308": json.dumps(cam | {"depth_to_color": [[1e308, 0, 0, 0], [0, 1, 0, 0],
                                                                     [0, 0, 1, 0], [0, 0, 0, 1]]}),
        "top-level-list": json.dumps([cam]),
        "invalid-json": '{"fx": 525,',
        "binary": rng.integers(0, 256, 600, dtype=np.uint8).tobytes(),
        "empty": "",
    }
    cases = []
    for name, body in bodies.items():
        raw = body if isinstance(body, bytes) else body.encode()
        rgb, dep, camera = _write_pair(d / name, good_depth, good_colour, raw)
        cases.append(Case(id=f"camera/{name}", argv=("segment", "--json", str(rgb)), names=str(camera),
                          inputs=(rgb, dep, camera), family="camera"))
    return cases


def _groundtruth_cases(root: Path, rng: np.random.Generator) -> list[Case]:
    d = root / "groundtruth"
    depth, colour = _pair_arrays(rng)
    good_depth, good_colour = _png(depth), _png(colour)
    valid = {"scenes": {"frame": {"objects": [{"name": "box_1", "category": "box",
                                               "bbox": [21, 16, 32, 24]}]}}}
    deep = "[" * 100_000 + "]" * 100_000
    text = json.dumps(valid)
    bodies: dict[str, str | bytes] = {
        "nested-100000-deep": deep,
        "nested-100000-deep-in-scenes": text.replace('"objects": [', '"objects": [' + deep + ", "),
        "int-400-digits-bbox": text.replace("[21, 16, 32, 24]", "[21, 16, 1" + "0" * 400 + ", 24]"),
        "float-1e308-bbox": text.replace("[21, 16, 32, 24]", "[21, 16, 1e308, 24]"),
        "nan-bbox": text.replace("[21, 16, 32, 24]", "[NaN, 16, 32, 24]"),
        "top-level-list": json.dumps([valid]),
        "scenes-a-string": json.dumps({"scenes": "frame"}),
        "invalid-json": text[:-3],
        "binary": rng.integers(0, 256, 600, dtype=np.uint8).tobytes(),
    }
    cases = []
    for name, body in bodies.items():
        folder = d / name
        rgb, dep, camera = _write_pair(folder, good_depth, good_colour, json.dumps(_camera()).encode())
        gt = folder / "groundtruth.json"
        gt.write_bytes(body if isinstance(body, bytes) else body.encode())
        db = root / "out" / f"gt-{name}.h5"
        cases.append(Case(id=f"groundtruth/{name}", argv=("train", str(folder), "--db", str(db), "--jobs", "1"),
                          names=str(gt), inputs=(rgb, dep, camera, gt), family="groundtruth"))
    return cases


# ----------------------------------------------------------------------------- --config and options

def _config_cases(root: Path, rng: np.random.Generator, scene: Path, view: Path) -> list[Case]:
    d = root / "config"
    d.mkdir(parents=True)
    cases = []
    folder = d / "folder.toml"
    folder.mkdir()
    cases.append(Case(id="config/folder", argv=("segment", "--json", str(scene), "--config", str(folder)),
                      names=str(folder), family="config"))
    bodies: dict[str, str | bytes] = {
        "binary": rng.integers(0, 256, 600, dtype=np.uint8).tobytes(),
        "segment-scalar": "segment = 5\n",
        "segment-list": "segment = [1, 2]\n",
        "invalid-toml": "[segment\nz_max = 1\n",
        "value-wrong-type": "[segment]\nplane_distance = \"one centimetre\"\n",
        "value-nan": "[segment]\nplane_distance = nan\n",
        "value-negative": "[segment]\nplane_distance = -1.0\n",
        "value-zero": "[segment]\nplane_distance = 0.0\n",
        "unknown-key": "[segment]\nplane_distanse = 0.01\n",
        "tuple-wrong-length": "[segment]\ntable_normal = [0, 1]\n",
        "tuple-of-strings": "[segment]\ntable_normal = [\"a\", \"b\", \"c\"]\n",
    }
    for name, body in bodies.items():
        path = d / f"{name}.toml"
        path.write_bytes(body if isinstance(body, bytes) else body.encode())
        cases.append(Case(id=f"config/{name}", argv=("segment", "--json", str(scene), "--config", str(path)),
                          names=str(path), inputs=(path, scene), family="config"))
    describe = d / "describe-scalar.toml"
    describe.write_text("describe = 5\n")
    cases.append(Case(id="config/train-describe-scalar",
                      argv=("train", str(view.parent.parent), "--db", str(root / "out" / "cfg.h5"), "--config",
                            str(describe)), names=str(describe), inputs=(describe,), family="config"))
    return cases


def _option_cases(root: Path, scene: Path, view: Path) -> list[Case]:
    d = root / "options"
    d.mkdir(parents=True)
    cases = []
    for value in ("-1", "0", "nan", "inf", "-inf"):
        cases.append(Case(id=f"option/describe-radius-{value}", argv=("describe", "--json", str(view), "--radius",
                                                                      value),
                          names="--radius", inputs=(view,), family="option"))
        cases.append(Case(id=f"option/train-radius-{value}",
                          argv=("train", str(view.parent.parent), "--db", str(root / "out" / f"r{value}.h5"),
                                "--radius", value, "--jobs", "1"),
                          names="--radius", inputs=(view,), family="option"))
    for option in ("--plane-distance", "--z-max", "--height-max"):
        for value in ("0", "-1", "nan"):
            cases.append(Case(id=f"option/segment{option[1:]}-{value}",
                              argv=("segment", "--json", str(scene), option, value), names=option,
                              inputs=(scene,), family="option"))
    cases.append(Case(id="option/radius-not-a-number", argv=("describe", str(view), "--radius", "abc"),
                      names="--radius", family="option"))
    cases.append(Case(id="option/unknown-option", argv=("describe", str(view), "--radiuss", "1"),
                      names="--radiuss", family="option"))
    cases.append(Case(id="option/missing-argument", argv=("describe",), names="VIEW", family="option"))
    newline_missing = d / "no\nsuch.pcd"
    cases.append(Case(id="option/newline-in-missing-name", argv=("describe", str(newline_missing)),
                      names=str(newline_missing).replace("\n", "\\n"), family="option"))
    newline_bad = d / "bad\nname.pcd"
    newline_bad.write_text("not a pcd\n")
    cases.append(Case(id="option/newline-in-bad-file-name", argv=("describe", str(newline_bad)),
                      names=str(newline_bad).replace("\n", "\\n"), inputs=(newline_bad,), family="option"))
    return cases


# ----------------------------------------------------------------------------- model databases

def _db_records(rng: np.random.Generator) -> list[ViewRecord]:
    records = []
    for obj, (category, colour) in {"cup_1": ("cup", "red"), "box_1": ("box", "blue")}.items():
        for i in range(3):
            m = 40
            records.append(ViewRecord(
                name=obj, category=category, color=colour,
                descriptors={k: rng.random(width, dtype=np.float32) for k, width in DESCRIPTOR_SIZES.items()},
                cloud=rng.normal(size=(m, 3)).astype(np.float32),
                cloud_normals=rng.normal(size=(m, 3)).astype(np.float32),
                centroid=rng.normal(size=3), size=rng.random(3), n_points=400, pose=np.eye(4),
                source=f"/data/{obj}/{i}.pcd", time="2026-12-17T12:00:00+00:00", meta={"i": str(i)}))
    return records


def _damage(path: Path, how: str) -> None:
    with h5py.File(path, "r+") as f:
        if how == "stats-a-list":
            f["stats"].attrs["json"] = "[1, 2, 3]"
        elif how == "stats-not-json":
            f["stats"].attrs["json"] = "{accept: "
        elif how == "descriptor-wrong-width":
            del f["descriptors/vfh"]
            f["descriptors"].create_dataset("vfh", data=np.zeros((6, 300), np.float32), maxshape=(None, 300),
                                            chunks=(6, 300))
        elif how == "descriptor-nan":  # no view has a vfh (NaN rows: a key none of them has)
            data = f["descriptors/vfh"][()]
            data[:] = np.nan
            f["descriptors/vfh"][...] = data
        elif how == "missing-views-pose":
            del f["views/pose"]
        elif how == "missing-views-name":
            del f["views/name"]
        elif how == "missing-next-view-id":
            del f.attrs["next_view_id"]
        elif how == "broken-meta-row":
            f["views/meta"][2] = "{broken"
        elif how == "meta-row-a-list":
            f["views/meta"][1] = "[1, 2]"
        elif how == "newer-schema":
            f.attrs["schema_version"] = np.int64(99)
        elif how == "view-id-strings":
            del f["views/view_id"]
            f["views"].create_dataset("view_id", data=np.array(["a"] * 6, dtype=h5py.string_dtype()))
        else:  # pragma: no cover - a typo in the table below
            raise ValueError(how)


_DB_DAMAGE = ("stats-a-list", "stats-not-json", "descriptor-wrong-width", "descriptor-nan", "missing-views-pose",
              "missing-views-name", "missing-next-view-id", "broken-meta-row", "meta-row-a-list", "newer-schema",
              "view-id-strings")


def _db_commands(db: Path, out: Path, dataset: Path, scene: Path) -> dict[str, tuple[str, ...]]:
    """Every command that reads or writes a database, on ``db``."""
    return {
        "info": ("db", "info", str(db), "--json"),
        "list": ("db", "list", str(db), "--json"),
        "show": ("db", "show", str(db), "cup_1", "--json"),
        "export": ("db", "export", str(db), str(out)),
        "remove": ("db", "remove", str(db), "cup_1"),
        "recognize": ("recognize", str(scene), "--db", str(db), "--json", "--no-segment"),
        "train-append": ("train", str(dataset), "--db", str(db), "--append", "--jobs", "1"),
        "train-replace": ("train", str(dataset), "--db", str(db), "--jobs", "1"),
        "train-overwrite": ("train", str(dataset), "--db", str(db), "--jobs", "1", "--overwrite"),
    }


_WRITERS = ("remove", "train-append", "train-replace", "train-overwrite")


def _db_cases(root: Path, rng: np.random.Generator, dataset: Path, scene: Path) -> list[Case]:
    d = root / "db"
    d.mkdir(parents=True)
    base = d / "base.h5"
    ModelDB.create(base).append(_db_records(rng), stats={"accept": 40.0, "reject": 200.0, "unknown": 60.0})
    cases = []
    for how in _DB_DAMAGE:
        for command, argv in _db_commands(d / f"{how}.h5", d / f"{how}-export.txt", dataset, scene).items():
            if how == "newer-schema" and command not in _WRITERS + ("info",):
                continue  # reading a newer schema is refused the same way by every reader: one is enough
            if how == "descriptor-nan" and command in _WRITERS:
                continue  # a valid database: writing to it changes it, as it should
            if how != "newer-schema" and command in ("train-replace", "train-overwrite"):
                continue  # a damaged database may be replaced (--overwrite); without it train refuses any
            path = d / f"{how}-{command}.h5"
            path.write_bytes(base.read_bytes())
            _damage(path, how)
            argv = tuple(str(path) if a == str(d / f"{how}.h5") else a for a in argv)
            # NaN rows are how a database says a view lacks a descriptor: valid, nothing may crash or
            # print NaN (recognize finds nothing: exit 1).
            codes = ((1,) if command == "recognize" else (0,)) if how == "descriptor-nan" else (2,)
            cases.append(Case(id=f"db/{how}/{command}", argv=argv, codes=codes, names=str(path), inputs=(path,),
                              family="db", tags=frozenset({how, command})))
    # Random 64-byte corruptions: refused, or (when they hit unused bytes) the same dump as the original.
    size = base.stat().st_size
    reference = ("db", "export", str(base), "-")
    cases.append(Case(id="db/original/export", argv=reference, codes=(0,), inputs=(base,), family="db"))
    for i in range(N_DB_CORRUPTIONS):
        path = d / f"corrupt-{i:02d}.h5"
        raw = bytearray(base.read_bytes())
        at = int(rng.integers(0, size - 64))
        raw[at:at + 64] = rng.integers(0, 256, 64, dtype=np.uint8).tobytes()
        path.write_bytes(bytes(raw))
        cases.append(Case(id=f"db/corrupt-{i:02d}@{at}/export", argv=("db", "export", str(path), "-"),
                          codes=(0, 2), names=str(path), inputs=(path,), family="db",
                          same_as="db/original/export", tags=frozenset({"corrupt"})))
    return cases


# ----------------------------------------------------------------------------- all of it

def _valid_view_dataset(root: Path, rng: np.random.Generator) -> Path:
    """``root/views/cup_1/view.pcd``: a one-object, one-view training set (the base cloud)."""
    folder = root / "views" / "cup_1"
    folder.mkdir(parents=True)
    points, packed = _cloud(rng)
    path = folder / "view.pcd"
    path.write_text("\n".join(_header_lines()) + "\n" + _ascii_rows(points, packed))
    return path


def generate(root: str | Path, seed: int = 20261217) -> list[Case]:
    """Write every bad and edge input under ``root`` (an empty folder) and return their cases."""
    root = Path(root)
    rng = np.random.default_rng(seed)
    (root / "out").mkdir(parents=True, exist_ok=True)
    view = _valid_view_dataset(root, rng)
    cases = _pcd_cases(root, rng) + _png_cases(root, rng)
    scene = root / "png" / "valid" / "frame_rgb.png"
    cases += _camera_cases(root, rng) + _groundtruth_cases(root, rng)
    cases += _config_cases(root, rng, scene, view) + _option_cases(root, scene, view)
    cases += _db_cases(root, rng, view.parent.parent, view)
    ids = [c.id for c in cases]
    assert len(ids) == len(set(ids)), "case ids must be unique"
    return cases
