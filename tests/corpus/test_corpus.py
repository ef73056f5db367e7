"""Every bad and edge input of the corpus (corpus_cases.py) through the real CLI.

Each case runs in-process through ``kinrec.cli.main.main(argv)`` (fast: one import of the
libraries), and the ones that would hang without a fix plus a sample of the others also as real
subprocesses, to see stderr as a user does. Each must give its exit code (2 for bad input), exactly
one stderr line ``kinrec: error: ...`` naming the file (or the option) and no traceback, leave its
input files byte-for-byte unchanged, and print only strict JSON (no NaN) on stdout.
"""

from __future__ import annotations

import atexit
import contextlib
import hashlib
import json
import shutil
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest
from corpus_cases import Case, generate

from kinrec.cli.main import main

_ROOT = Path(tempfile.mkdtemp(prefix="kinrec-corpus-"))
atexit.register(shutil.rmtree, _ROOT, True)
CASES = generate(_ROOT)
BY_ID = {c.id: c for c in CASES}
_TIMEOUT = 60  # s; a case that takes longer hangs (a FIFO, a device read to the end)

def _params(cases: list[Case]) -> list:
    return [pytest.param(c, id=c.id) for c in cases]


class _Hang(Exception):
    pass


@contextlib.contextmanager
def _deadline(seconds: int):  # noqa: ANN202
    def fire(signum, frame):  # noqa: ANN001, ARG001
        raise _Hang(f"no answer in {seconds} s")

    old = signal.signal(signal.SIGALRM, fire)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def _digests(case: Case) -> dict[Path, str]:
    return {p: hashlib.sha256(p.read_bytes()).hexdigest() for p in case.inputs}


def _strict_json_lines(text: str) -> None:
    def refuse(token: str) -> None:
        raise AssertionError(f"stdout holds {token}, which is not JSON")

    for line in text.splitlines():
        if line.strip():
            json.loads(line, parse_constant=refuse)


def _check(case: Case, rc: int, out: str, err: str) -> None:
    assert "Traceback" not in err, err[-2000:]
    assert rc in case.codes, f"exit {rc}, expected {case.codes}; stderr: {err[-600:]!r}"
    if rc in (0, 1):  # done, or nothing recognised: no error line, and only strict JSON
        if "--json" in case.argv:
            _strict_json_lines(out)
        return
    lines = err.splitlines()
    assert len(lines) == 1, f"{len(lines)} stderr lines: {err[:1000]!r}"
    assert lines[0].startswith("kinrec: error: "), lines[0]
    if case.names is not None:
        assert case.names in lines[0], f"{case.names!r} not named in {lines[0]!r}"


def _run_in_process(case: Case, capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    capsys.readouterr()
    with _deadline(_TIMEOUT):
        rc = main(list(case.argv))
    captured = capsys.readouterr()
    return rc, captured.out, captured.err


_REFERENCE_OUT: dict[str, str] = {}


def _reference_output(case_id: str, capsys: pytest.CaptureFixture[str]) -> str:
    if case_id not in _REFERENCE_OUT:
        rc, out, _ = _run_in_process(BY_ID[case_id], capsys)
        assert rc == 0
        _REFERENCE_OUT[case_id] = out
    return _REFERENCE_OUT[case_id]


@pytest.mark.parametrize("case", _params(CASES))
def test_case_through_the_cli(case: Case, capsys: pytest.CaptureFixture[str]) -> None:
    before = _digests(case)
    rc, out, err = _run_in_process(case, capsys)
    _check(case, rc, out, err)
    if rc == 0 and case.same_as is not None:
        # Exit 0 on a damaged file is fine only when the damage changed nothing that is read.
        reference = _reference_output(case.same_as, capsys)
        assert out.replace(str(case.argv[2]), "<db>") == reference.replace(str(BY_ID[case.same_as].argv[2]), "<db>"), \
            "a damaged database was read without a word, with different contents"
    assert _digests(case) == before, "the input file was changed"


# As a user runs them (a fresh process each, ~8 s of imports): what would hang without the fix (a FIFO,
# /dev/zero), and one case of the families whose one line is printed by different code.
_SUBPROCESS = [BY_ID[i] for i in (
    "pcd/fifo", "pcd/link-to-dev-zero", "pcd/lie-count3-on-x", "option/newline-in-bad-file-name",
    "config/binary", "db/stats-a-list/info")]


@pytest.mark.parametrize("case", _params(_SUBPROCESS))
def test_case_as_a_user_runs_it(case: Case) -> None:
    before = _digests(case)
    proc = subprocess.run([sys.executable, "-c", "from kinrec.cli.main import run; run()", *case.argv],
                          capture_output=True, text=True, timeout=_TIMEOUT, stdin=subprocess.DEVNULL)
    _check(case, proc.returncode, proc.stdout, proc.stderr)
    assert _digests(case) == before


def test_the_corpus_covers_every_family() -> None:
    families = {c.family for c in CASES}
    assert families == {"pcd", "png", "camera", "groundtruth", "config", "option", "db"}
    assert len(CASES) >= 200
    # Cut after every one of the 11 header lines (and before the first).
    assert sum(c.id.startswith("pcd/cut-after-line-") for c in CASES) == 12
