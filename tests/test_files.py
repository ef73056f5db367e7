"""kinrec.files.read_bytes: one-line errors naming the file, bounded reads, regular files only on request."""

from __future__ import annotations

import pytest

from kinrec.errors import InputError
from kinrec.files import read_bytes


def test_whole_file_head_and_limit(tmp_path) -> None:  # noqa: ANN001
    path = tmp_path / "a.bin"
    path.write_bytes(b"0123456789")
    assert read_bytes(path, "PCD file") == b"0123456789"
    assert read_bytes(path, "PCD file", 10) == b"0123456789"
    assert read_bytes(path, "PCD file", 4, head=True) == b"0123"
    with pytest.raises(InputError, match=r"a\.bin: is over 9 bytes; that is too large for a camera file"):
        read_bytes(path, "camera file", 9)


@pytest.mark.parametrize(("make", "words"), [
    (lambda d: d / "absent.pcd", "PCD file not found"),
    (lambda d: d, "is a folder, not a PCD file"),
    (lambda d: (d / "loop.pcd").symlink_to(d / "loop.pcd") or d / "loop.pcd", "cannot read PCD file"),
])
def test_errors_name_the_file(tmp_path, make, words) -> None:  # noqa: ANN001
    path = make(tmp_path)
    with pytest.raises(InputError) as info:
        read_bytes(path, "PCD file")
    assert str(info.value).startswith(f"{path}: ") and words in str(info.value)
    assert "\n" not in str(info.value)


def test_streams_only_when_allowed(tmp_path) -> None:  # noqa: ANN001
    link = tmp_path / "zero.pcd"
    link.symlink_to("/dev/zero")
    with pytest.raises(InputError, match="not a regular file"):
        read_bytes(link, "PCD file", streams=False)
    assert read_bytes(link, "camera file", 16, head=True) == bytes(16)
    with pytest.raises(InputError, match="too large"):  # endless: stops at the limit
        read_bytes(link, "camera file", 1000)

