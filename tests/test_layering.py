"""Imports follow the data flow ``io -> segment -> features -> db -> recognize -> evaluate -> cli``.

Every module's imports (module-level and inside functions, ``TYPE_CHECKING`` blocks included) are
read with ``ast`` and compared by stage rank: a module may import only from its own stage or earlier
ones. ``kinrec/__init__.py`` and ``kinrec/config.py`` sit at rank 0 with the shared types: the
package root re-exports only ``errors``/``frame``, ``files`` reads a user's file with one-line errors for
every stage, and ``config`` layers TOML and command-line
overrides onto any frozen dataclass without knowing the pipelines (the registry, at recognize's rank,
names which table belongs to which method).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "kinrec"

RANK = {"__init__": 0, "allocator": 0, "config": 0, "errors": 0, "files": 0, "frame": 0, "geometry": 0,
        "workers": 0, "io": 1, "render": 1, "segment": 2, "features": 3, "db": 4, "recognize": 5,
        "evaluate": 6, "cli": 7}


def _stage(module: str) -> str:
    """``kinrec.recognize.vfh`` -> ``recognize``; ``kinrec`` -> ``__init__``."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def _module_name(path: Path) -> str:
    rel = path.relative_to(PACKAGE.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _imports(path: Path, here: str | None = None) -> list[tuple[int, str]]:
    """(line, absolute module name) of every kinrec import in the file, at any depth; ``here``: the
    file's module name (default: from its path under ``kinrec/``)."""
    tree = ast.parse(path.read_text(), str(path))
    here = here or _module_name(path)
    package = here if path.name == "__init__.py" else here.rpartition(".")[0]
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names if a.name.split(".")[0] == "kinrec"]
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # relative: resolve against this module's package
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                name = ".".join(base + ([node.module] if node.module else []))
            else:
                name = node.module or ""
            if name.split(".")[0] != "kinrec":
                continue
            if name == "kinrec":  # `from kinrec import io` imports the stage io
                out += [(node.lineno, f"kinrec.{a.name}") for a in node.names]
            else:
                out.append((node.lineno, name))
    return out


MODULES = sorted(PACKAGE.rglob("*.py"))


def test_every_package_has_a_rank() -> None:
    stages = {_stage(_module_name(p)) for p in MODULES}
    assert stages <= set(RANK), f"give these a stage rank: {sorted(stages - set(RANK))}"


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_no_upward_import(path: Path) -> None:
    here = _stage(_module_name(path))
    upward = [f"line {line}: {name} ({_stage(name)}, rank {RANK.get(_stage(name))})"
              for line, name in _imports(path) if RANK.get(_stage(name), 0) > RANK[here]]
    assert not upward, f"{path.relative_to(PACKAGE)} ({here}, rank {RANK[here]}) imports upward: {upward}"


def test_features_never_import_db_recognize_or_cli() -> None:
    bad = [f"{p.relative_to(PACKAGE)}:{line} {name}" for p in PACKAGE.joinpath("features").rglob("*.py")
           for line, name in _imports(p) if _stage(name) in ("db", "recognize", "cli")]
    assert not bad


def test_the_walker_sees_function_level_and_relative_imports(tmp_path: Path) -> None:
    # A lazy import inside a function is how upward imports used to hide (calibration -> evaluate).
    src = tmp_path / "calibration.py"
    src.write_text("import numpy\n\ndef f():\n    from kinrec.evaluate.metrics import auc\n"
                   "    from ..cli import main\n    return auc, main\n")
    assert _imports(src, "kinrec.recognize.calibration") == [(4, "kinrec.evaluate.metrics"), (5, "kinrec.cli")]
    assert len([i for p in MODULES for i in _imports(p)]) > 200  # the real walk finds the imports
