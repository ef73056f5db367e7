"""What the fuzz harnesses share: a scratch file per process, seeds, and the one allowed error.

Each ``fuzz/fuzz_<reader>.py`` feeds atheris' byte strings to one reader through a real file (the
readers take paths) and lets only ``kinrec.errors.InputError`` through: any other exception, a hang
(libFuzzer's ``-timeout``) or running out of memory (``-rss_limit_mb``) is a crash that atheris
reports with the input that caused it. Run them with ``make fuzz`` (``FUZZ_SECONDS`` each).
"""

from __future__ import annotations

import atexit
import os
import shutil
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path

import atheris

SCRATCH = Path(tempfile.mkdtemp(prefix="kinrec-fuzz-"))
atexit.register(shutil.rmtree, SCRATCH, True)


def seed_dir(name: str, seeds: dict[str, bytes]) -> str:
    """A folder of seed inputs (valid files to mutate from)."""
    folder = SCRATCH / f"seeds-{name}"
    folder.mkdir(exist_ok=True)
    for file_name, data in seeds.items():
        (folder / file_name).write_bytes(data)
    return str(folder)


def run(name: str, one_input: Callable[[bytes], None], seeds: dict[str, bytes]) -> None:
    """Fuzz ``one_input`` with atheris; ``sys.argv`` passes libFuzzer flags (e.g. -max_total_time=60)."""
    argv = [sys.argv[0], *sys.argv[1:]]
    if not any(not a.startswith("-") for a in argv[1:]):
        argv.append(seed_dir(name, seeds))  # libFuzzer's corpus folder: start from the seeds
    atheris.Setup(argv, one_input)
    atheris.Fuzz()


def write(path: Path, data: bytes) -> Path:
    with open(path, "wb") as fp:
        fp.write(data)
    return path


def pid_file(name: str) -> Path:
    return SCRATCH / f"{os.getpid()}-{name}"
