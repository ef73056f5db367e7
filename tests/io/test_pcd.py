"""PCD reading/writing: round trips, PCL's real files, and every bad-input case."""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from kinrec.errors import InputError
from kinrec.frame import Frame
from kinrec.io.pcd import (
    NotAPointCloudError,
    pack_rgb,
    read_pcd,
    read_pcd_header,
    unpack_rgb,
    write_pcd,
)

ENCODINGS = ("ascii", "binary", "binary_compressed")
HEADER = ("VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH {w}\nHEIGHT {h}\n"
          "VIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA {data}\n")


def _frame(n: int = 12, *, shape=None, colors=True, normals=True, labels=True, nan_rows=(), seed=0) -> Frame:
    rng = np.random.default_rng(seed)
    pts = rng.uniform(-2, 2, size=(n, 3)).astype(np.float32)
    pts[list(nan_rows)] = np.nan
    nrm = rng.normal(size=(n, 3)).astype(np.float32)
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    return Frame(points=pts,
                 colors=rng.integers(0, 256, size=(n, 3), dtype=np.uint8) if colors else None,
                 normals=nrm if normals else None,
                 labels=rng.integers(0, 50, size=n).astype(np.int32) if labels else None,
                 shape=shape)


def _assert_same(a: Frame, b: Frame, atol: float = 0.0) -> None:
    np.testing.assert_allclose(a.points, b.points, atol=atol, rtol=0, equal_nan=True)
    for name in ("colors", "labels"):
        x, y = getattr(a, name), getattr(b, name)
        assert (x is None) == (y is None), name
        if x is not None:
            np.testing.assert_array_equal(x, y)
    if a.normals is not None:
        np.testing.assert_allclose(a.normals, b.normals, atol=atol, rtol=0)
    assert a.shape == b.shape


# ----------------------------------------------------------------------------- round trips

@pytest.mark.parametrize("encoding", ENCODINGS)
@pytest.mark.parametrize("shape", [None, (3, 4)])
def test_round_trip_all_fields(tmp_path, encoding, shape):
    frame = _frame(12, shape=shape, nan_rows=(2, 7))
    path = write_pcd(tmp_path / "c.pcd", frame, encoding=encoding)
    back = read_pcd(path)
    _assert_same(frame, back, atol=1e-9 if encoding == "ascii" else 0.0)
    assert back.meta["pcd_data"] == encoding
    assert np.isnan(back.points[[2, 7]]).all()
    assert [p.name for p in tmp_path.iterdir()] == ["c.pcd"]  # no temporary file left behind


@pytest.mark.parametrize("encoding", ENCODINGS)
def test_round_trip_xyz_only(tmp_path, encoding):
    frame = _frame(5, colors=False, normals=False, labels=False)
    back = read_pcd(write_pcd(tmp_path / "c.pcd", frame, encoding=encoding))
    _assert_same(frame, back, atol=1e-9 if encoding == "ascii" else 0.0)
    assert back.colors is None and back.normals is None and back.labels is None


@settings(max_examples=25, deadline=None)
@given(n=st.integers(1, 40), encoding=st.sampled_from(ENCODINGS), organised=st.booleans(),
       seed=st.integers(0, 2**16))
def test_round_trip_property(n, encoding, organised, seed):
    shape = (2, n // 2) if organised and n % 2 == 0 else None
    frame = _frame(n, shape=shape, seed=seed)
    with tempfile.TemporaryDirectory() as tmp:
        back = read_pcd(write_pcd(Path(tmp) / "p.pcd", frame, encoding=encoding))
    _assert_same(frame, back, atol=1e-9 if encoding == "ascii" else 0.0)


def test_colours_that_are_nan_as_floats_survive_every_encoding(tmp_path):
    # 0xFFFF0000 (opaque red) is a NaN bit pattern as float32: PCL writes rgb as TYPE U in ASCII.
    colors = np.array([[255, 0, 0], [255, 255, 255], [0, 0, 0], [128, 1, 2]], dtype=np.uint8)
    assert np.isnan(pack_rgb(colors[:1])).all()
    frame = Frame(points=np.ones((4, 3)), colors=colors)
    for encoding in ENCODINGS:
        back = read_pcd(write_pcd(tmp_path / f"{encoding}.pcd", frame, encoding=encoding))
        np.testing.assert_array_equal(back.colors, colors)
    header = (tmp_path / "ascii.pcd").read_text().split("DATA")[0]
    assert "FIELDS x y z rgb" in header and "TYPE F F F U" in header
    assert "TYPE F F F F" in (tmp_path / "binary.pcd").read_bytes().split(b"DATA")[0].decode()


def test_pack_unpack_inverse():
    rng = np.random.default_rng(3)
    c = rng.integers(0, 256, size=(100, 3), dtype=np.uint8)
    np.testing.assert_array_equal(unpack_rgb(pack_rgb(c)), c)
    np.testing.assert_array_equal(unpack_rgb(pack_rgb(c).view(np.uint32)), c)


def test_drop_nan_keeps_order_and_attributes(tmp_path):
    frame = _frame(12, shape=(3, 4), nan_rows=(0, 5))
    path = write_pcd(tmp_path / "c.pcd", frame)
    kept = read_pcd(path, drop_nan=True)
    keep = np.setdiff1d(np.arange(12), [0, 5])
    assert kept.shape is None and len(kept) == 10
    np.testing.assert_array_equal(kept.points, frame.points[keep])
    np.testing.assert_array_equal(kept.labels, frame.labels[keep])
    np.testing.assert_array_equal(kept.pixels, np.stack([keep % 4, keep // 4], axis=1))


def test_organised_header_written(tmp_path):
    path = write_pcd(tmp_path / "c.pcd", _frame(6, shape=(2, 3)), encoding="ascii")
    header = path.read_text()
    assert "WIDTH 3" in header and "HEIGHT 2" in header and "POINTS 6" in header


@pytest.mark.parametrize("encoding", ENCODINGS)
def test_open3d_reads_what_we_write_and_we_read_open3d(tmp_path, encoding):
    o3d = pytest.importorskip("open3d")
    frame = _frame(30, labels=False)
    write_pcd(tmp_path / "ours.pcd", frame, encoding=encoding)
    cloud = o3d.io.read_point_cloud(str(tmp_path / "ours.pcd"))
    np.testing.assert_allclose(np.asarray(cloud.points), frame.points, atol=1e-6)
    np.testing.assert_allclose(np.asarray(cloud.colors) * 255, frame.colors, atol=0.51)
    np.testing.assert_allclose(np.asarray(cloud.normals), frame.normals, atol=1e-6)
    o3d.io.write_point_cloud(str(tmp_path / "theirs.pcd"), cloud, write_ascii=False, compressed=True)
    back = read_pcd(tmp_path / "theirs.pcd")
    np.testing.assert_allclose(back.points, frame.points, atol=1e-6)
    np.testing.assert_array_equal(back.colors, frame.colors)


# ----------------------------------------------------------------------------- PCL's tolerances

def test_pcl_header_tolerances(tmp_path):
    # No VERSION (v0.6), COLUMNS for FIELDS, no COUNT, no HEIGHT, tabs and repeated spaces, comments.
    path = tmp_path / "old.pcd"
    path.write_text("# .PCD v.6\nCOLUMNS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 2\nPOINTS 2\nDATA ascii\n"
                    "1\t2  3\n 4 5 6 \n")
    frame = read_pcd(path)
    np.testing.assert_array_equal(frame.points, [[1, 2, 3], [4, 5, 6]])
    assert read_pcd_header(path).version is None


def test_single_point_ascii(tmp_path):
    path = tmp_path / "one.pcd"
    path.write_text(HEADER.format(w=1, h=1, n=1, data="ascii") + "1 2 3\n")
    np.testing.assert_array_equal(read_pcd(path).points, [[1, 2, 3]])


def test_separate_rgb_fields_and_uint_rgba(tmp_path):
    path = tmp_path / "c.pcd"
    path.write_text("VERSION .7\nFIELDS x y z r g b\nSIZE 4 4 4 1 1 1\nTYPE F F F U U U\nWIDTH 1\nHEIGHT 1\n"
                    "POINTS 1\nDATA ascii\n0 0 1 10 20 30\n")
    np.testing.assert_array_equal(read_pcd(path).colors, [[10, 20, 30]])
    path.write_text("VERSION .7\nFIELDS x y z rgba\nSIZE 4 4 4 4\nTYPE F F F U\nWIDTH 1\nHEIGHT 1\n"
                    f"POINTS 1\nDATA ascii\n0 0 1 {0xFF0A141E}\n")
    np.testing.assert_array_equal(read_pcd(path).colors, [[10, 20, 30]])


# ----------------------------------------------------------------------------- real files

def test_mosd_learn0(data_dir):
    path = data_dir / "mosd" / "learn" / "learn0.pcd"
    frame = read_pcd(path)
    assert frame.shape == (480, 640) and len(frame) == 640 * 480
    assert frame.labels is not None and frame.colors is not None
    finite = frame.finite_mask
    assert 0 < finite.sum() < len(frame)  # NaNs kept in place
    assert (frame.labels[~finite] == 0).all()  # the README: label 0 = invalid (NaN) point
    assert set(np.unique(frame.labels[finite] // 10)) >= {0, 2}  # table and a first object
    assert frame.intrinsics is not None and frame.intrinsics.fx == 525.0
    dropped = read_pcd(path, drop_nan=True)
    assert len(dropped) == finite.sum() and dropped.finite_mask.all()


def test_vfh_view_with_normals_and_pixels(data_dir):
    folder = data_dir / "vfh_views" / "000.580.67"
    path = sorted(folder.glob("*_nxyz.pcd"))[0]
    frame = read_pcd(path)
    assert frame.shape is None and frame.finite_mask.all()
    assert frame.normals is not None and frame.pixels is not None and frame.colors is not None
    np.testing.assert_allclose(np.linalg.norm(frame.normals, axis=1), 1, atol=1e-3)
    assert (frame.pixels >= 0).all() and (frame.pixels[:, 0] < 640).all() and (frame.pixels[:, 1] < 480).all()
    assert read_pcd_header(path).version == ".7"
    # The header's WIDTH is the point count.
    assert len(frame) == read_pcd_header(path).width


def test_vfh_descriptor_file_is_not_a_point_cloud(data_dir):
    path = sorted((data_dir / "vfh_views" / "000.580.67").glob("*_vfh.pcd"))[0]
    with pytest.raises(NotAPointCloudError) as info:
        read_pcd(path)
    assert isinstance(info.value, InputError)
    assert info.value.fields == ("vfh",)
    assert path.name in str(info.value) and "\n" not in str(info.value)


def test_milk_color(exactness_dirs):
    frame = read_pcd(exactness_dirs[0] / "pcl_samples" / "milk_color.pcd")
    assert frame.shape is None and len(frame) == 13704
    assert frame.colors is not None and len(np.unique(frame.colors, axis=0)) > 100


# ----------------------------------------------------------------------------- bad input

def _expect_error(path: Path, *words: str, cls: type[Exception] = InputError) -> InputError:
    with pytest.raises(cls) as info:
        read_pcd(path)
    text = str(info.value)
    assert path.name in text, text
    assert "\n" not in text, text
    for word in words:
        assert word in text, text
    return info.value


def _binary_pcd(tmp_path: Path, encoding: str, n: int = 50) -> Path:
    return write_pcd(tmp_path / f"good_{encoding}.pcd", _frame(n), encoding=encoding)


def test_truncated_binary(tmp_path):
    raw = _binary_pcd(tmp_path, "binary").read_bytes()
    bad = tmp_path / "cut.pcd"
    bad.write_bytes(raw[:-40])
    _expect_error(bad, "truncated")


def test_truncated_binary_compressed_real_file(tmp_path, data_dir):
    raw = (data_dir / "pcl_samples" / "milk.pcd").read_bytes()
    bad = tmp_path / "milk_cut.pcd"
    bad.write_bytes(raw[: len(raw) // 2])
    _expect_error(bad, "truncated")


def test_truncated_binary_compressed(tmp_path):
    raw = _binary_pcd(tmp_path, "binary_compressed").read_bytes()
    bad = tmp_path / "cut.pcd"
    bad.write_bytes(raw[:-5])
    _expect_error(bad, "truncated")
    header_only = tmp_path / "header_only.pcd"
    header_only.write_bytes(raw[: raw.index(b"DATA")] + b"DATA binary_compressed\n\x01\x02")
    _expect_error(header_only, "truncated")


def test_corrupt_binary_compressed_sizes(tmp_path):
    raw = bytearray(_binary_pcd(tmp_path, "binary_compressed").read_bytes())
    at = raw.index(b"DATA binary_compressed\n") + len(b"DATA binary_compressed\n")
    raw[at + 4: at + 8] = (12345).to_bytes(4, "little")  # wrong uncompressed size
    bad = tmp_path / "sizes.pcd"
    bad.write_bytes(bytes(raw))
    _expect_error(bad, "corrupt")


def test_truncated_ascii_rows_and_partial_row(tmp_path, exactness_dirs):
    lines = (exactness_dirs[0] / "pcl_samples" / "bun0.pcd").read_text().splitlines()
    bad = tmp_path / "bun_cut.pcd"
    bad.write_text("\n".join(lines[:-10]) + "\n")
    _expect_error(bad, "truncated", "397")
    partial = tmp_path / "bun_partial.pcd"
    partial.write_text("\n".join(lines[:-1]) + "\n" + lines[-1][: len(lines[-1]) // 2] + "\n")
    _expect_error(partial, "ASCII")


@pytest.mark.parametrize("drop, words", [("FIELDS", ("missing FIELDS",)), ("SIZE", ("missing SIZE",)),
                                          ("DATA", ("no DATA line",))])
def test_missing_header_lines(tmp_path, drop, words):
    text = HEADER.format(w=1, h=1, n=1, data="ascii") + "1 2 3\n"
    bad = tmp_path / f"no_{drop.lower()}.pcd"
    bad.write_text("\n".join(line for line in text.splitlines() if not line.startswith(drop)) + "\n")
    _expect_error(bad, *words)


def test_malformed_header_lines(tmp_path):
    cases = {
        "garbage.pcd": HEADER.replace("HEIGHT {h}\n", "HEIGHT {h}\nhello world\n"),
        "bad_width.pcd": HEADER.replace("WIDTH {w}", "WIDTH many"),
        "short_size.pcd": HEADER.replace("SIZE 4 4 4", "SIZE 4 4"),
        "bad_type.pcd": HEADER.replace("TYPE F F F", "TYPE F F Q"),
        "bad_viewpoint.pcd": HEADER.replace("VIEWPOINT 0 0 0 1 0 0 0", "VIEWPOINT 0 0"),
    }
    for name, template in cases.items():
        bad = tmp_path / name
        bad.write_text(template.format(w=1, h=1, n=1, data="ascii") + "1 2 3\n")
        _expect_error(bad)


def test_points_not_width_times_height(tmp_path):
    bad = tmp_path / "points.pcd"
    bad.write_text(HEADER.format(w=2, h=2, n=3, data="ascii") + "1 2 3\n" * 3)
    _expect_error(bad, "POINTS 3", "2 x 2")


def test_unknown_data_kind(tmp_path):
    bad = tmp_path / "kind.pcd"
    bad.write_text(HEADER.format(w=1, h=1, n=1, data="binary_zstd") + "1 2 3\n")
    _expect_error(bad, "binary_zstd")


def test_empty_cloud(tmp_path):
    bad = tmp_path / "empty.pcd"
    bad.write_text(HEADER.format(w=0, h=1, n=0, data="ascii"))
    _expect_error(bad, "empty")


def test_all_nan_cloud(tmp_path):
    bad = write_pcd(tmp_path / "nan.pcd", Frame(points=np.full((6, 3), np.nan), shape=(2, 3)))
    _expect_error(bad, "NaN")


def test_missing_file_folder_and_empty_file(tmp_path):
    _expect_error(tmp_path / "absent.pcd", "not found")
    folder = tmp_path / "dir.pcd"
    folder.mkdir()
    _expect_error(folder, "folder")
    empty = tmp_path / "zero.pcd"
    empty.write_bytes(b"")
    _expect_error(empty, "empty")
    png = tmp_path / "image.pcd"
    png.write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(range(256)) * 10)
    _expect_error(png)


def test_write_rejects_empty_frame_and_unknown_encoding(tmp_path):
    with pytest.raises(ValueError):
        write_pcd(tmp_path / "e.pcd", Frame(points=np.zeros((0, 3))))
    with pytest.raises(ValueError):
        write_pcd(tmp_path / "e.pcd", _frame(3), encoding="zip")  # type: ignore[arg-type]
    with pytest.raises(InputError) as info:
        write_pcd(tmp_path / "no" / "such" / "dir.pcd", _frame(3))
    assert "dir.pcd" in str(info.value)


# ----------------------------------------------------------------------------- CLI mapping

def test_cli_maps_input_error_to_exit_2_one_line(tmp_path, capsys):
    from kinrec.cli import main as cli
    from kinrec.io import load_frame

    bad = tmp_path / "broken.pcd"
    bad.write_text(HEADER.format(w=2, h=2, n=3, data="ascii"))

    def probe(path: str) -> None:
        load_frame(path)

    before = list(cli.app.registered_commands)
    cli.app.command("io-probe-test")(probe)
    try:
        rc = cli.main(["io-probe-test", str(bad)])
    finally:
        cli.app.registered_commands[:] = before
    err = capsys.readouterr().err
    assert rc == 2
    assert "Traceback" not in err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("kinrec: error: ") and "broken.pcd" in lines[0]


def test_crlf_ascii_and_padding_fields(tmp_path):
    crlf = tmp_path / "crlf.pcd"
    crlf.write_bytes(HEADER.format(w=2, h=1, n=2, data="ascii").replace("\n", "\r\n").encode()
                     + b"1 2 3\r\nnan nan nan\r\n")
    np.testing.assert_array_equal(read_pcd(crlf).points, [[1, 2, 3], [np.nan] * 3])
    padded = tmp_path / "pad.pcd"  # PCL writes '_' for padding bytes in binary files
    padded.write_bytes(b"VERSION 0.7\nFIELDS x y z _ _\nSIZE 4 4 4 1 1\nTYPE F F F U U\nCOUNT 1 1 1 1 1\n"
                       b"WIDTH 1\nHEIGHT 1\nPOINTS 1\nDATA binary\n"
                       + np.array([1, 2, 3], np.float32).tobytes() + b"\x00\x00")
    np.testing.assert_array_equal(read_pcd(padded).points, [[1, 2, 3]])
