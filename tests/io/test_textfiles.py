"""Hostile small text files (issue 14's list) give one-line errors: here through the ground-truth reader."""

from __future__ import annotations

import pytest

from kinrec.errors import InputError
from kinrec.io.textfiles import MAX_NESTING, parse_json, read_text

HOSTILE_GT = {
    "deep": ('{"scenes": ' + "[" * 100_000 + "]" * 100_000 + "}", "nested too deeply"),
    "deep_just_over": ("[" * (MAX_NESTING + 1) + "]" * (MAX_NESTING + 1), "nested too deeply"),
    "long_int": ('{"scenes": {"a": {"objects": [{"name": "x", "centroid": [1' + "0" * 5000 + ', 0, 1]}]}}}',
                 "unreadable number"),
    "huge_int": ('{"scenes": {"a": {"objects": [{"name": "x", "centroid": [1' + "0" * 400 + ', 0, 1]}]}}}',
                 "finite number"),
    "huge_label": ('{"scenes": {"a": {"objects": [{"name": "x", "mask_labels": [1' + "0" * 400 + ']}]}}}',
                   "32-bit integer"),
    "nan": ('{"scenes": {"a": {"objects": [{"name": "x", "centroid": [NaN, 0, 1]}]}}}', "finite number"),
    "syntax": ('{"scenes": ', "not valid JSON"),
}


@pytest.mark.parametrize("case", HOSTILE_GT)
def test_hostile_ground_truth_gives_one_line(tmp_path, case):
    from kinrec.io.groundtruth import load_groundtruth

    text, words = HOSTILE_GT[case]
    path = tmp_path / "groundtruth.json"
    path.write_text(text)
    with pytest.raises(InputError) as info:
        load_groundtruth(path)
    message = str(info.value)
    assert "groundtruth.json" in message and "\n" not in message and len(message) < 400, message
    assert words in message, message


def test_limits_and_folders(tmp_path):
    path = tmp_path / "f.json"
    path.write_text("[1, 2]" + " " * 100)
    with pytest.raises(InputError, match="too large"):
        read_text(path, "camera file", 50)
    assert parse_json(read_text(path, "camera file", 1000), path, "camera file") == [1, 2]
    with pytest.raises(InputError, match="is a folder, not a camera file"):
        read_text(tmp_path, "camera file", 1000)
    assert read_text(path, "x", 1000).startswith("[1, 2]")
    inside = tmp_path / "ok.json"
    inside.write_text("[" * MAX_NESTING + "]" * MAX_NESTING)
    assert read_text(inside, "x", 1000)


@pytest.mark.parametrize("case", ["deep", "long_int", "syntax"])
def test_hostile_object_meta_gives_one_line(tmp_path, case):
    from kinrec.io.datasets import read_object_meta

    (tmp_path / "object.json").write_text(HOSTILE_GT[case][0])
    with pytest.raises(InputError) as info:
        read_object_meta(tmp_path)
    assert "object.json" in str(info.value) and "\n" not in str(info.value)


def _fifo_fed(tmp_path, data: bytes):  # noqa: ANN001, ANN202
    """A named pipe (what ``--camera <(...)`` hands over) with a thread writing ``data`` into it."""
    import os
    import threading

    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)

    def feed() -> None:
        with open(fifo, "wb") as f:
            try:
                f.write(data)
            except BrokenPipeError:  # the reader stopped at its limit
                pass

    thread = threading.Thread(target=feed, daemon=True)
    thread.start()
    return fifo, thread


def test_a_pipe_is_read_and_an_endless_one_stops_at_the_limit(tmp_path) -> None:  # noqa: ANN001
    fifo, thread = _fifo_fed(tmp_path, b"[1, 2]")
    assert read_text(fifo, "camera file", 1000) == "[1, 2]"
    thread.join(5)
    fifo.unlink()
    fifo, thread = _fifo_fed(tmp_path, b"[" + b" " * 1_000_000)  # a stat() of a pipe says size 0
    with pytest.raises(InputError, match="over 1000 bytes"):
        read_text(fifo, "camera file", 1000)
    thread.join(5)
