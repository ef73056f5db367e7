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
