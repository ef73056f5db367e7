"""Every failure is one stderr line with its own exit code: 2 bad input, 3 a crash (never 1)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from kinrec.cli import console
from kinrec.cli.main import INTERNAL_ERROR, main
from kinrec.frame import Frame
from kinrec.io.pcd import write_pcd


def _view(path, n: int = 400, seed: int = 0):  # noqa: ANN001, ANN202
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(n, 3))
    d[:, 2] = -np.abs(d[:, 2])
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    write_pcd(path, Frame(points=(0.05 * d + [0, 0, 0.8]).astype(np.float32)))
    return path


def test_a_crash_is_exit_3_with_one_line_and_a_hint(tmp_path, capsys, monkeypatch) -> None:  # noqa: ANN001
    import kinrec.recognize.description as description

    def broken(*args, **kwargs):  # noqa: ANN002, ANN003, ANN202
        raise ZeroDivisionError("a bug\nover two lines")

    monkeypatch.setattr(description, "describe_whole_view", broken)
    view = _view(tmp_path / "v.pcd")
    assert main(["describe", str(view)]) == INTERNAL_ERROR == 3
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert err.startswith("kinrec: internal error: ZeroDivisionError: a bug\\nover two lines")
    assert "--debug" in err
    with pytest.raises(ZeroDivisionError):
        main(["--debug", "describe", str(view)])


def test_usage_errors_are_one_line(capsys) -> None:  # noqa: ANN001
    for argv in (["describe", "x.pcd", "--radius", "nan"], ["describe", "x.pcd", "--radius", "abc"],
                 ["describe", "x.pcd", "--radiuss", "1"], ["describe"], ["no-such-command"]):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and err.startswith("kinrec: error: "), (argv, err)


def test_a_newline_in_a_file_name_is_escaped(tmp_path, capsys) -> None:  # noqa: ANN001
    bad = tmp_path / "two\nlines.pcd"
    bad.write_text("not a pcd\n")
    assert main(["describe", str(bad)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "two\\nlines.pcd" in err


def test_json_output_never_holds_nan(capsys) -> None:  # noqa: ANN001
    console.emit_json({"a": float("nan"), "b": np.array([1.0, np.inf]), "c": {"d": [np.float32("nan"), 2]}})
    line = capsys.readouterr().out

    def refuse(token: str) -> None:
        raise AssertionError(token)

    assert json.loads(line, parse_constant=refuse) == {"a": None, "b": [1.0, None], "c": {"d": [None, 2]}}


def test_describe_reduces_a_view_above_max_points_and_says_so(tmp_path, capsys) -> None:  # noqa: ANN001
    view = _view(tmp_path / "dense.pcd", n=6000)
    assert main(["describe", str(view), "--json", "--max-points", "1000"]) == 0
    captured = capsys.readouterr()
    record = json.loads(captured.out)
    assert record["n_points"] <= 1000
    assert "6000 points reduced to" in captured.err and "--max-points 0" in captured.err
    assert main(["describe", str(view), "--json", "--max-points", "0"]) == 0
    assert json.loads(capsys.readouterr().out)["n_points"] == 6000


@pytest.mark.parametrize("value", ["0", "-1", "nan", "inf"])
def test_lengths_must_be_finite_and_positive(tmp_path, capsys, value) -> None:  # noqa: ANN001
    view = _view(tmp_path / "v.pcd")
    assert main(["segment", str(view), "--plane-distance", value]) == 2
    assert "--plane-distance" in capsys.readouterr().err
    toml = tmp_path / "c.toml"
    toml.write_text(f"[segment]\nplane_distance = {value if value != 'inf' else 'inf'}\n")
    assert main(["segment", str(view), "--config", str(toml)]) == 2
    assert str(toml) in capsys.readouterr().err
