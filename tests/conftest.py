"""Shared fixtures: where the real sensor data and PCL references live, and how tests skip without them."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("KINREC_SHARED", ROOT.parent / "shared"))
DATA = SHARED / "data"
REFERENCE = SHARED / "reference"
SAMPLES = ROOT / "samples"
# A few PCL views and PCL 1.13's outputs on them, laid out as ../shared (see tests/data/README.md):
# the descriptor-exactness tests run on these in a clone without ../shared.
CLONE_DATA = ROOT / "tests" / "data"


def _need(path: Path) -> Path:
    if not path.exists():
        pytest.skip(f"needs {path} (real sensor data / PCL references kept beside the project in "
                    "../shared); absent in this clone")
    return path


@pytest.fixture(scope="session")
def data_dir() -> Path:
    """../shared/data, or skip with the reason."""
    return _need(DATA)


@pytest.fixture(scope="session")
def reference_dir() -> Path:
    """../shared/reference (PCL 1.13 outputs), or skip with the reason."""
    return _need(REFERENCE)


@pytest.fixture(scope="session")
def samples_dir() -> Path:
    return SAMPLES


@pytest.fixture(scope="session")
def exactness_dirs() -> tuple[Path, Path]:
    """(data, reference) folders for the PCL-exactness tests: ../shared's when present (every view),
    else the subset kept in tests/data (same layout, same files), so exactness is checked in any clone."""
    if (DATA / "vfh_views").is_dir() and (REFERENCE / "vfh_views").is_dir():
        return DATA, REFERENCE
    return CLONE_DATA / "data", CLONE_DATA / "reference"



# Test files that load the OpenNI2 runtime into the test process. They run first: the runtime has been
# seen to crash (SIGSEGV inside OpenNI2) when it is loaded after this process has started Dask worker
# processes and SIGKILLed writer subprocesses, and a crash would end the whole run.
_OPENNI_IN_PROCESS = {"test_openni.py", "test_capture.py"}


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    first = [item for item in items if item.path.name in _OPENNI_IN_PROCESS]
    if first:
        rest = [item for item in items if item.path.name not in _OPENNI_IN_PROCESS]
        items[:] = first + rest
