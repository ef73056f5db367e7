"""Fixtures shared by the recognition tests: a database of ``samples/train`` (the milk carton of
PCL's table scene and three other objects' views, every descriptor) and that scene, made once."""

from __future__ import annotations

from pathlib import Path

import pytest

from kinrec.io import load_frame
from kinrec.recognize.training import build_models, describe_jobs, jobs_from_folders


@pytest.fixture(scope="session")
def models(samples_dir: Path):
    """``ModelViews`` of every view of ``samples/train`` (read-only: tests share it)."""
    jobs, _ = jobs_from_folders(samples_dir / "train")
    return build_models(describe_jobs(jobs).records)


@pytest.fixture(scope="session")
def scene(samples_dir: Path):
    return load_frame(samples_dir / "milk_cartoon_all_small_clorox.pcd")
