"""PCD files (PCL's Point Cloud Data format) to and from ``Frame``.

All three encodings (``ascii``, ``binary``, ``binary_compressed``), organised (HEIGHT > 1) and
unorganised clouds. The header is parsed and validated here, following PCL 1.13's
``pcl::PCDReader::readHeader`` (whitespace-separated tokens, ``#`` comments, missing ``COUNT``
meaning 1, missing ``HEIGHT`` meaning 1, ``POINTS`` = ``WIDTH`` x ``HEIGHT``), so that every bad
file fails with a one-line ``InputError`` naming the file and the problem. The binary payloads are
decoded by pypcd4 (LZF for ``binary_compressed``); ASCII rows are parsed with ``numpy.loadtxt``
into pypcd4's record dtype, splitting on any run of whitespace as PCL does (pypcd4 itself splits on
single spaces only, returns a 0-d array for one point and does not check the row count). Writing
uses pypcd4 for ``ascii`` and ``binary``; ``binary_compressed`` is written here (same layout)
because pypcd4 silently falls back to ``binary`` when LZF cannot shrink the data.

Fields read into the ``Frame``: ``x y z``; colour from ``rgb`` / ``rgba`` (packed float or uint32,
0xAARRGGBB) or separate ``r g b``; ``normal_x normal_y normal_z``; ``label``; ``u v`` (the pixel a
point of a segmented view came from). Other fields (curvature, descriptors, ...) are ignored.
A PCD without ``x y z`` (e.g. PCL's ``*_vfh.pcd`` descriptor files) raises ``NotAPointCloudError``.
"""

from __future__ import annotations

import io
import os
import re
import struct
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import lzf
import numpy as np
from pypcd4 import Encoding, MetaData, PointCloud

from kinrec.errors import InputError
from kinrec.files import read_bytes
from kinrec.frame import Frame, Intrinsics
from kinrec.io.atomic import replacing

PcdEncoding = Literal["ascii", "binary", "binary_compressed"]

_ENCODINGS = ("ascii", "binary", "binary_compressed")
_KEYWORDS = ("VERSION", "FIELDS", "COLUMNS", "SIZE", "TYPE", "COUNT", "WIDTH", "HEIGHT", "VIEWPOINT",
             "POINTS", "DATA")
_VALID_SIZES = {"F": (4, 8), "U": (1, 2, 4, 8), "I": (1, 2, 4, 8)}
_IDENTITY_VIEWPOINT = (0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0)
# A header is a few hundred bytes; a file with no DATA line in this many bytes is not a PCD.
_MAX_HEADER_BYTES = 1 << 16
# The fields read into a Frame hold one value per point (COUNT 1); pypcd4 renames a counted x to x__0000.
_SCALAR_FIELDS = ("x", "y", "z", "rgb", "rgba", "r", "g", "b", "normal_x", "normal_y", "normal_z", "label",
                  "u", "v")
# LZF turns at most 3 bytes into 264 (a longest back-reference): a larger claimed ratio is a lie.
_LZF_MAX_RATIO = 88


class NotAPointCloudError(InputError):
    """A valid PCD that holds no ``x y z`` fields (a descriptor file such as PCL's ``*_vfh.pcd``).

    ``fields`` lists what the file does hold, so a caller walking a dataset can say what it skipped.
    """

    def __init__(self, message: str, path: str | os.PathLike[str] | None = None,
                 fields: tuple[str, ...] = ()) -> None:
        super().__init__(message, path)
        self.fields = fields


@dataclass(frozen=True)
class PcdHeader:
    """The parsed header of a PCD file.

    Attributes:
        fields, sizes, types, counts: one entry per field (types are 'F', 'U' or 'I').
        width, height, points: cloud layout; ``points == width * height``.
        viewpoint: (tx, ty, tz, qw, qx, qy, qz) acquisition pose.
        data: 'ascii', 'binary' or 'binary_compressed'.
        version: the VERSION line's value, or None when absent (PCD v0.5/0.6 files).
        data_offset: byte offset of the payload (just after the DATA line).
    """

    fields: tuple[str, ...]
    sizes: tuple[int, ...]
    types: tuple[str, ...]
    counts: tuple[int, ...]
    width: int
    height: int
    points: int
    data: str
    viewpoint: tuple[float, ...] = _IDENTITY_VIEWPOINT
    version: str | None = None
    data_offset: int = 0

    @property
    def is_point_cloud(self) -> bool:
        return {"x", "y", "z"} <= set(self.fields)

    @property
    def is_organized(self) -> bool:
        return self.height > 1

    @property
    def point_size(self) -> int:
        """Bytes per point in the binary encodings."""
        return sum(s * c for s, c in zip(self.sizes, self.counts))

    def metadata(self) -> MetaData:
        """The same header as pypcd4 ``MetaData``."""
        return MetaData(fields=self.fields, size=self.sizes, type=self.types, count=self.counts,
                        points=self.points, width=self.width, height=self.height, version="0.7",
                        viewpoint=self.viewpoint, data=Encoding(self.data))


def _ints(tokens: list[str], key: str, path: Path, lineno: int) -> tuple[int, ...]:
    try:
        values = tuple(int(t) for t in tokens)
    except ValueError:
        raise InputError(f"malformed PCD header line {lineno}: {key} needs integers, got "
                         f"{' '.join(tokens)[:60]!r}", path) from None
    if any(v < 0 for v in values):
        raise InputError(f"malformed PCD header line {lineno}: {key} has a negative value", path)
    return values


def _is_number(token: str) -> bool:
    try:
        float(token)
    except ValueError:
        return False
    return True


def _parse_header(raw: bytes, path: Path) -> PcdHeader:
    """Parse and validate the header at the start of ``raw`` (the file's bytes)."""
    values: dict[str, list[str]] = {}
    lines: dict[str, int] = {}
    pos, lineno, data_offset = 0, 0, None
    limit = min(len(raw), _MAX_HEADER_BYTES)
    while pos < limit:
        end = raw.find(b"\n", pos)
        end = len(raw) if end < 0 else end
        line_bytes, pos = raw[pos:end], end + 1
        lineno += 1
        line = line_bytes.decode("latin-1").strip()
        if not line or line.startswith("#"):
            continue
        tokens = line.split()
        key = tokens[0].upper()
        if key not in _KEYWORDS:
            if "FIELDS" in values and _is_number(tokens[0]):
                raise InputError(f"malformed PCD header: no DATA line before the data (line {lineno}: "
                                 f"{line[:40]!r})", path)
            raise InputError(f"malformed PCD header line {lineno}: {line[:60]!r}", path)
        key = "FIELDS" if key == "COLUMNS" else key
        values[key], lines[key] = tokens[1:], lineno
        if key == "DATA":
            data_offset = min(pos, len(raw))
            break
    if data_offset is None:
        if len(raw) == 0:
            raise InputError("empty file (no PCD header)", path)
        raise InputError("not a PCD file: header has no DATA line", path)

    for key in ("FIELDS", "SIZE", "TYPE"):
        if key not in values:
            raise InputError(f"malformed PCD header: missing {key} line", path)
    fields = tuple(values["FIELDS"])
    n = len(fields)
    if n == 0:
        raise InputError(f"malformed PCD header line {lines['FIELDS']}: FIELDS is empty", path)
    sizes = _ints(values["SIZE"], "SIZE", path, lines["SIZE"])
    types = tuple(t.upper() for t in values["TYPE"])
    counts = _ints(values["COUNT"], "COUNT", path, lines["COUNT"]) if "COUNT" in values else (1,) * n
    for key, seq in (("SIZE", sizes), ("TYPE", types), ("COUNT", counts)):
        if len(seq) != n:
            raise InputError(f"malformed PCD header: {key} has {len(seq)} entries for {n} FIELDS", path)
    for name, t, s, c in zip(fields, types, sizes, counts):
        if t not in _VALID_SIZES or s not in _VALID_SIZES[t]:
            raise InputError(f"unsupported PCD field {name!r}: TYPE {t} SIZE {s}", path)
        if c < 1:
            raise InputError(f"malformed PCD header: field {name!r} has COUNT {c}", path)
        if c != 1 and name in _SCALAR_FIELDS:
            raise InputError(f"malformed PCD header: field {name!r} has COUNT {c}; it holds one value per "
                             "point (COUNT 1)", path)
    named = [f for f in fields if f != "_"]  # '_' marks padding, which may repeat
    if len(set(named)) != len(named):
        raise InputError(f"malformed PCD header: repeated field names in FIELDS {' '.join(fields)}", path)

    def one_int(key: str) -> int | None:
        if key not in values:
            return None
        got = _ints(values[key], key, path, lines[key])
        if len(got) != 1:
            raise InputError(f"malformed PCD header line {lines[key]}: {key} needs one integer", path)
        return got[0]

    width, height, points = one_int("WIDTH"), one_int("HEIGHT"), one_int("POINTS")
    if points is None:
        if width is None:
            raise InputError("malformed PCD header: missing POINTS and WIDTH lines", path)
        points = width * (1 if height is None else height)
    if width is None:
        if height not in (None, 1):
            raise InputError(f"malformed PCD header: HEIGHT {height} given but no WIDTH", path)
        width = points
    height = 1 if height is None else height
    if width * height != points:
        raise InputError(f"PCD header says POINTS {points} but WIDTH x HEIGHT is {width} x {height} "
                         f"= {width * height}", path)

    data = (values["DATA"] or [""])[0].lower()
    if data not in _ENCODINGS:
        raise InputError(f"unknown PCD DATA kind {data!r} (expected ascii, binary or binary_compressed)",
                         path)
    viewpoint = _IDENTITY_VIEWPOINT
    if "VIEWPOINT" in values:
        try:
            viewpoint = tuple(float(v) for v in values["VIEWPOINT"])
        except ValueError:
            viewpoint = ()
        if len(viewpoint) != 7:
            raise InputError(f"malformed PCD header line {lines['VIEWPOINT']}: VIEWPOINT needs 7 numbers "
                             "(tx ty tz qw qx qy qz)", path)
    version = values["VERSION"][0] if values.get("VERSION") else None
    return PcdHeader(fields=fields, sizes=sizes, types=types, counts=counts, width=width, height=height,
                     points=points, data=data, viewpoint=viewpoint, version=version,
                     data_offset=data_offset)


def read_pcd_header(path: str | Path) -> PcdHeader:
    """Parse and validate only the header of a PCD file (cheap: reads at most 64 KiB).

    Raises ``InputError`` for a malformed header; does not check the payload.
    """
    path = Path(path)
    return _parse_header(read_bytes(path, "PCD file", _MAX_HEADER_BYTES, head=True, streams=False), path)


def _check_payload(header: PcdHeader, raw: bytes, path: Path) -> None:
    """Detect truncated binary / binary_compressed payloads before decoding them."""
    have = len(raw) - header.data_offset
    if header.data == "ascii":
        # Size sanity check before parsing: every value takes a character and a separator.
        least = header.points * 2 * sum(header.counts) - 1
        if have < least:
            raise InputError(f"truncated PCD: POINTS {header.points} need at least {least} bytes of ASCII "
                             f"data, the file has {have}", path)
    elif header.data == "binary":
        need = header.points * header.point_size
        if have < need:
            raise InputError(f"truncated PCD: POINTS {header.points} need {need} bytes of binary data, "
                             f"the file has {have}", path)
    elif header.data == "binary_compressed":
        if have < 8:
            raise InputError(f"truncated PCD: binary_compressed data has {have} bytes, need at least 8",
                             path)
        compressed, uncompressed = struct.unpack_from("<II", raw, header.data_offset)
        need = header.points * header.point_size
        if uncompressed != need:
            raise InputError(f"corrupt PCD: binary_compressed data unpacks to {uncompressed} bytes, "
                             f"POINTS {header.points} need {need}", path)
        if have - 8 < compressed:
            raise InputError(f"truncated PCD: binary_compressed data has {have - 8} of {compressed} "
                             "compressed bytes", path)
        if uncompressed > _LZF_MAX_RATIO * compressed:
            raise InputError(f"corrupt PCD: {compressed} LZF bytes cannot unpack to {uncompressed}", path)


def _read_ascii(header: PcdHeader, raw: bytes, path: Path) -> np.ndarray:
    dtype = header.metadata().build_dtype()
    text = io.BytesIO(raw[header.data_offset:])
    try:
        # delimiter=None: any run of spaces/tabs, as PCL's reader (token_compress_on).
        data = np.loadtxt(text, dtype=dtype, ndmin=1, max_rows=header.points, comments=None)
    except ValueError as exc:
        detail = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        columns = re.search(r"requires (\d+) columns but (\d+) were found at row (\d+)", detail)
        if columns:
            need, got, row = columns.groups()
            detail = f"data row {row} has {got} values, the header's fields need {need}"
        raise InputError(f"truncated or malformed ASCII PCD data ({detail})", path) from None
    if len(data) < header.points:
        raise InputError(f"truncated PCD: POINTS {header.points} but the ASCII data has {len(data)} rows",
                         path)
    return data


def _read_binary(header: PcdHeader, raw: bytes, path: Path) -> np.ndarray:
    # pypcd4 re-reads the header; hand it a canonical one so its simpler parser (which stops after
    # ten lines and ignores COLUMNS/missing COUNT) sees exactly what was validated here.
    canonical = header.metadata().compose_header().encode()
    blob = io.BytesIO(canonical + raw[header.data_offset:])
    try:
        data = PointCloud.from_fileobj(blob).pc_data  # type: ignore[arg-type]
    except Exception as exc:  # lzf / numpy errors on corrupt payloads
        detail = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise InputError(f"corrupt PCD {header.data} data ({detail})", path) from None
    if len(data) != header.points:
        raise InputError(f"truncated PCD: POINTS {header.points} but the data holds {len(data)}", path)
    return data


def unpack_rgb(packed: np.ndarray) -> np.ndarray:
    """PCL packed colour -> (N, 3) uint8 RGB.

    packed: (N,) float32 (the bits of 0xAARRGGBB, PCL's ``rgb`` field) or any integer dtype
    (``rgba``). Alpha is ignored.
    """
    packed = np.ascontiguousarray(packed)
    if packed.dtype == np.float32:
        u = packed.view(np.uint32)
    elif packed.dtype == np.float64:  # an 8-byte float field: the value, not the bits
        u = packed.astype(np.uint32)
    else:
        u = packed.astype(np.uint32)
    rgb = np.empty((len(u), 3), dtype=np.uint8)
    rgb[:, 0] = (u >> 16) & 255
    rgb[:, 1] = (u >> 8) & 255
    rgb[:, 2] = u & 255
    return rgb


def pack_rgb(colors: np.ndarray, alpha: int = 255) -> np.ndarray:
    """(N, 3) uint8 RGB -> (N,) float32 packed as PCL's ``PointXYZRGB::rgb`` (0xAARRGGBB bits).

    PCL 1.13's ``PointXYZRGB`` sets alpha to 255, so that is the default here.
    """
    c = np.asarray(colors, dtype=np.uint32).reshape(-1, 3)
    u = (np.uint32(alpha) << 24) | (c[:, 0] << 16) | (c[:, 1] << 8) | c[:, 2]
    return u.astype(np.uint32).view(np.float32)


def _frame_from_records(data: np.ndarray, header: PcdHeader, path: Path) -> Frame:
    names = set(data.dtype.names or ())
    points = np.empty((len(data), 3), dtype=np.float32)
    for i, axis in enumerate("xyz"):
        points[:, i] = data[axis]
    # Per-column tests: numpy's all(axis=1) over 3 columns is ~10x slower on 640x480 clouds.
    finite = np.isfinite(points[:, 0]) & np.isfinite(points[:, 1]) & np.isfinite(points[:, 2])
    if not finite.any():
        raise InputError(f"PCD has no finite points (all {len(points)} are NaN)", path)

    colors = None
    for name in ("rgb", "rgba"):
        if name in names:
            colors = unpack_rgb(data[name])
            break
    if colors is None and {"r", "g", "b"} <= names:
        colors = np.stack([data["r"], data["g"], data["b"]], axis=1).astype(np.uint8)
    normals = None
    if {"normal_x", "normal_y", "normal_z"} <= names:
        normals = np.stack([data["normal_x"], data["normal_y"], data["normal_z"]], axis=1).astype(np.float32)
    labels = data["label"].astype(np.int32) if "label" in names else None
    pixels = None
    if {"u", "v"} <= names:
        uv = np.stack([data["u"], data["v"]], axis=1).astype(np.float64)
        pixels = np.where(np.isfinite(uv), np.rint(uv), -1).astype(np.int32)

    shape = (header.height, header.width) if header.is_organized else None
    intrinsics = None
    if shape is not None:
        # Organised clouds here come from a Kinect-style sensor; the mOSD and PCL sample scenes
        # project exactly with the Kinect v1 defaults (see ../shared/reference/README.md).
        intrinsics = Intrinsics() if (header.width, header.height) == (640, 480) \
            else Intrinsics().scaled(header.width, header.height)
    meta = {"pcd_fields": header.fields, "pcd_data": header.data, "viewpoint": header.viewpoint}
    return Frame(points=points, colors=colors, shape=shape, intrinsics=intrinsics, labels=labels,
                 normals=normals, pixels=pixels, source=path, meta=meta)


def read_pcd(path: str | Path, *, drop_nan: bool = False) -> Frame:
    """Read a PCD file into a ``Frame``.

    Organised files (HEIGHT > 1) give an organised frame of HEIGHT x WIDTH points with NaN rows
    kept (``frame.shape`` set, Kinect v1 intrinsics scaled to the size); ``drop_nan=True`` returns
    only the finite points, unorganised, input order kept (PCL's ``removeNaNFromPointCloud``).

    ``frame.meta`` holds ``pcd_fields``, ``pcd_data`` (encoding) and ``viewpoint``.

    Raises
    ------
    NotAPointCloudError
        the file is a valid PCD without ``x y z`` (a descriptor file).
    InputError
        missing/unreadable file, malformed header, POINTS != WIDTH*HEIGHT, unknown DATA
        kind, truncated or corrupt data, an empty cloud, or a cloud with no finite point.
    """
    path = Path(path)
    raw = read_bytes(path, "PCD file", streams=False)
    header = _parse_header(raw, path)
    if not header.is_point_cloud:
        raise NotAPointCloudError(f"not a point cloud: the PCD has no x y z fields (fields: "
                                  f"{' '.join(header.fields)[:80]})", path, fields=header.fields)
    if header.points == 0:
        raise InputError("empty point cloud (POINTS 0)", path)
    _check_payload(header, raw, path)
    data = _read_ascii(header, raw, path) if header.data == "ascii" else _read_binary(header, raw, path)
    frame = _frame_from_records(data, header, path)
    return frame.dropna() if drop_nan else frame


def _save_compressed(cloud: PointCloud, fp: io.BufferedWriter) -> None:
    """PCL's binary_compressed layout: header, uint32 compressed and uncompressed sizes, LZF of the
    fields stored one after another (structure of arrays).

    pypcd4 silently writes plain binary when LZF does not shrink the data (python-lzf returns None);
    PCL always writes the compressed form, and so does this, giving LZF room to grow.
    """
    data = cloud.pc_data
    raw = b"".join(np.ascontiguousarray(data[name]).tobytes() for name in data.dtype.names or ())
    compressed = lzf.compress(raw, 2 * len(raw) + 64)
    fp.write(cloud.metadata.compose_header(data=Encoding.BINARY_COMPRESSED).encode())
    fp.write(struct.pack("<II", len(compressed), len(raw)))
    fp.write(compressed)


def write_pcd(path: str | Path, frame: Frame, *, encoding: PcdEncoding = "binary") -> Path:
    """Write a ``Frame`` as a PCD file readable by PCL 1.13 and ``read_pcd``.

    Fields: ``x y z`` (float32); ``rgb`` when ``frame.colors`` is set, packed as PCL's
    ``PointXYZRGB`` (alpha 255; float32 bits in the binary encodings, and - as PCL's ASCII writer
    does - TYPE U decimal in ASCII, because many packed colours are NaN as floats); ``normal_x
    normal_y normal_z`` when ``frame.normals`` is set; ``label`` (uint32, or int32 if any label is
    negative) when ``frame.labels`` is set. ``WIDTH``/``HEIGHT`` are the organised size when
    ``frame.shape`` is set, else N x 1. NaN points are written as they are.

    ASCII floats are written by pypcd4 with 10 decimals (fixed point): exact to 1e-10, not to
    the last float32 bit for tiny values.

    The file is written to a temporary name and renamed, so a reader never sees half a file.
    Returns the path written. Raises ``InputError`` if the file cannot be written, ``ValueError`` for
    an empty frame or an unknown encoding.
    """
    path = Path(path)
    if encoding not in _ENCODINGS:
        raise ValueError(f"unknown PCD encoding {encoding!r}; use one of {', '.join(_ENCODINGS)}")
    n = len(frame)
    if n == 0:
        raise ValueError("cannot write an empty frame as PCD")
    columns: list[np.ndarray] = [frame.points[:, 0], frame.points[:, 1], frame.points[:, 2]]
    names: list[str] = ["x", "y", "z"]
    types: list[type] = [np.float32] * 3
    if frame.colors is not None:
        packed = pack_rgb(frame.colors)
        if encoding == "ascii":
            columns.append(packed.view(np.uint32))
            types.append(np.uint32)
        else:
            columns.append(packed)
            types.append(np.float32)
        names.append("rgb")
    if frame.normals is not None:
        normals = np.asarray(frame.normals, dtype=np.float32)
        columns += [normals[:, 0], normals[:, 1], normals[:, 2]]
        names += ["normal_x", "normal_y", "normal_z"]
        types += [np.float32] * 3
    if frame.labels is not None:
        labels = np.asarray(frame.labels)
        label_type = np.int32 if (labels.size and labels.min() < 0) else np.uint32
        columns.append(labels.astype(label_type))
        names.append("label")
        types.append(label_type)

    cloud = PointCloud.from_points(columns, names, types)
    if frame.shape is not None:
        h, w = frame.shape
        cloud.metadata.width, cloud.metadata.height = w, h
    try:
        # Not durable: a flush per file would cost a capture frames; the rename alone keeps readers safe.
        with replacing(path, durable=False) as tmp, open(tmp, "wb") as fp:
            if encoding == "binary_compressed":
                _save_compressed(cloud, fp)
            else:
                cloud.save(fp, encoding=Encoding(encoding))
    except OSError as exc:
        raise InputError(f"cannot write PCD ({exc.strerror or exc})", path) from None
    return path
