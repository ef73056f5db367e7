"""`segment --out` on a disk that fills up midway leaves no partial set of object files (issue 14)."""

from __future__ import annotations

from pathlib import Path

import pytest

import kinrec.io.pcd as pcd
from kinrec.errors import InputError
from kinrec.io import load_frame
from kinrec.segment import SegmentConfig, segment
from kinrec.segment.export import write_outputs

SCENE = "milk_cartoon_all_small_clorox.pcd"


def test_a_failed_write_removes_the_objects_already_written(tmp_path: Path, samples_dir: Path,
                                                            monkeypatch) -> None:  # noqa: ANN001
    frame = load_frame(samples_dir / SCENE)
    seg = segment(frame, "auto", SegmentConfig())
    assert len(seg.objects) >= 2
    real = pcd.write_pcd
    calls = []

    def fills_up(path, *args, **kwargs):  # noqa: ANN001, ANN002, ANN003, ANN202
        calls.append(path)
        if len(calls) == 2:
            raise InputError("cannot write PCD (No space left on device)", path)
        return real(path, *args, **kwargs)

    monkeypatch.setattr(pcd, "write_pcd", fills_up)
    with pytest.raises(InputError, match="No space"):
        write_outputs(frame, seg, tmp_path / "out", "scene")
    assert list((tmp_path / "out").iterdir()) == []


def test_a_failed_overlay_leaves_no_label_image(tmp_path: Path, samples_dir: Path, monkeypatch) -> None:  # noqa: ANN001
    """The disk fills up at the last file (the overlay PNG): nothing of the scene is left, not even the
    label image written just before it, and no temporary file."""
    import errno
    import os

    import kinrec.io.atomic as atomic

    frame = load_frame(samples_dir / SCENE)
    seg = segment(frame, "auto", SegmentConfig())
    real = atomic.write_bytes

    def fills_up(path, data, **kwargs):  # noqa: ANN001, ANN003, ANN202
        if str(path).endswith("_overlay.png"):
            with atomic.replacing(path, **kwargs) as tmp:
                tmp.write_bytes(data[: len(data) // 2])
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real(path, data, **kwargs)

    monkeypatch.setattr(atomic, "write_bytes", fills_up)
    with pytest.raises(InputError, match=r"scene_overlay\.png: cannot write file \(No space left on device\)"):
        write_outputs(frame, seg, tmp_path / "out", "scene")
    assert list((tmp_path / "out").iterdir()) == []
    monkeypatch.setattr(atomic, "write_bytes", real)
    names = {p.name for p in write_outputs(frame, seg, tmp_path / "out", "scene")}
    assert names == {"scene_labels.png", "scene_overlay.png"} | {f"scene_object{o.index}.pcd" for o in seg.objects}
    assert names == {p.name for p in (tmp_path / "out").iterdir()}
