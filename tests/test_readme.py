"""The README's library example runs as printed (on the committed samples)."""

from __future__ import annotations

import os
import re
from pathlib import Path

from kinrec.cli.main import main

ROOT = Path(__file__).resolve().parents[1]


def test_library_example_runs(tmp_path: Path, capsys, monkeypatch) -> None:
    text = (ROOT / "README.md").read_text()
    block = re.search(r"## Using it as a library\n\n```python\n(.*?)```", text, re.S)
    assert block, "README lost its library example"
    code = block.group(1)
    assert 'ModelDB("models/demo.h5")' in code  # the database `make demo` trains
    db = tmp_path / "models" / "demo.h5"
    assert main(["train", str(ROOT / "samples" / "train"), "--db", str(db), "--json"]) == 0
    capsys.readouterr()
    (tmp_path / "samples").symlink_to(ROOT / "samples")
    monkeypatch.chdir(tmp_path)  # the example's relative paths: samples/ and models/demo.h5
    exec(compile(code, "README.md", "exec"), {"__name__": "readme_example"})
    printed = capsys.readouterr().out.splitlines()
    # one line per detection: name, confidence, then the pose matrix; the milk carton is named
    assert printed and printed[0].startswith("milk ")
    assert os.path.exists("models/demo.h5")
