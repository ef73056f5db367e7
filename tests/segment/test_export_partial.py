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
