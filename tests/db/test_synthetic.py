"""The synthetic database generator (kinrec.db.synthetic): realistic, reproducible histograms."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from kinrec.db import DESCRIPTOR_SIZES
from kinrec.db.synthetic import FPFH_HUE_BLOCKS, VFH_BLOCKS, SyntheticViews, load_reference_seeds, seeds_from_views
from kinrec.features import chi_square_many


@pytest.fixture(scope="module")
def generator(reference_dir: Path) -> SyntheticViews:
    return SyntheticViews(load_reference_seeds(reference_dir / "vfh_views"), n_objects=40, seed=5)


def test_reference_seeds_are_the_eight_objects(reference_dir: Path) -> None:
    seeds = load_reference_seeds(reference_dir / "vfh_views")
    assert [len(s) for s in seeds] == [16, 21, 20, 15, 16, 16, 16, 14]
    assert all(s.shape[1] == 308 for s in seeds)


def test_histograms_are_normalised_like_pcl(generator: SyntheticViews) -> None:
    b = generator.batch(0, 700)
    assert b["vfh"].shape == (700, 308) and b["fpfh_hue"].shape == (700, 255)
    for key, blocks in (("vfh", VFH_BLOCKS), ("fpfh_hue", FPFH_HUE_BLOCKS)):
        h = b[key]
        assert h.dtype == np.float32 and np.all(h >= 0)
        for lo, hi in blocks:
            sums = h[:, lo:hi].sum(axis=1)
            # Every block sums to 100, except the VFH distance block, empty in the paper's binning.
            assert np.allclose(sums, 100, atol=1e-2) or np.allclose(sums, 0)
    assert np.allclose(b["vfh"][:, 135:180], 0)
    assert (b["vfh"] == 0).mean() > 0.3  # sparse like real VFHs: empty bins stay empty


def test_batches_are_reproducible_and_independent_of_the_split(generator: SyntheticViews) -> None:
    whole = generator.batch(1000, 3100)
    parts = [generator.batch(lo, hi) for lo, hi in ((1000, 1500), (1500, 2049), (2049, 3100))]
    for key in whole:
        np.testing.assert_array_equal(np.concatenate([p[key] for p in parts]), whole[key])
    np.testing.assert_array_equal(generator.batch(0, 10)["vfh"], generator.batch(0, 10)["vfh"])
    other = SyntheticViews(generator.seeds, generator.n_objects, seed=6).batch(0, 10)["vfh"]
    assert not np.array_equal(other, generator.batch(0, 10)["vfh"])


def test_views_of_an_object_are_nearer_than_other_families(generator: SyntheticViews) -> None:
    """Nearest-neighbour structure of a real database: a view's nearest views are of its own object
    (or a sibling made from the same real object), views from other real objects are far."""
    m = generator.batch(0, 4000)["vfh"]
    obj = generator.objects_of(0, 4000)
    base = generator.base[obj]
    own, other_family = [], []
    for q in range(0, 4000, 97):
        d = chi_square_many(m[q], m)
        d[q] = np.inf
        own.append(d[obj == obj[q]].min())
        other_family.append(d[base != base[q]].min())
    assert np.median(own) < 0.6 * np.median(other_family)
    assert 2 < np.median(own) < 60  # the papers' scale: correct matches ~20-30


def test_records_are_database_rows(generator: SyntheticViews) -> None:
    records = generator.records(10, 13, cloud_points=50)
    assert len(records) == 3
    r = records[0]
    assert set(r.descriptors) >= set(DESCRIPTOR_SIZES)
    assert all(len(v) == DESCRIPTOR_SIZES[k] for k, v in r.descriptors.items())
    np.testing.assert_array_equal(r.descriptors["vfh"], generator.batch(10, 11)["vfh"][0])
    assert r.cloud.shape == (50, 3) and r.cloud_normals.shape == (50, 3)


def test_seeds_from_views_groups_by_object() -> None:
    m = np.arange(12, dtype=np.float32).reshape(6, 2)
    names = np.array(["b", "a", "b", "c", "a", "b"])
    seeds = seeds_from_views(m, names)
    assert [s[:, 0].tolist() for s in seeds] == [[0, 4, 10], [2, 8], [6]]
