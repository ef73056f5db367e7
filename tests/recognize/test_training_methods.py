"""Training for some methods only (``train_database(methods=...)``, ``kinrec train --methods``):
only the descriptor keys those methods need are computed and stored, bit for bit those of a full
training; only their calibrations run (the fused combiner only with ``fused``); a later append keeps
the database's methods; a method the database was not trained for is refused with what to re-train."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from kinrec.db import ModelDB
from kinrec.errors import InputError
from kinrec.recognize.description import descriptor_keys
from kinrec.recognize.fused import STATS_KEY as FUSED_KEY
from kinrec.recognize.registry import (
    TRAINED_METHODS,
    get_method,
    method_descriptors,
    method_names,
    parse_methods,
)
from kinrec.recognize.training import describe_jobs, jobs_from_folders, train_database

TWO = ("vfh", "fpfh-hue")


def test_parse_methods_validates_and_orders_by_the_registry() -> None:
    assert parse_methods(None) is None and parse_methods("") is None and parse_methods("all") is None
    assert parse_methods("fpfh-hue, vfh") == TWO  # registry order, spaces ignored
    assert parse_methods(["orb", "vfh"]) == ("vfh", "orb")
    with pytest.raises(InputError, match="unknown method 'vhf'; choose one of vfh"):
        parse_methods("vfh,vhf")


def test_method_descriptors_are_the_union_of_the_methods_keys() -> None:
    assert method_descriptors(None) is None
    keys = method_descriptors(TWO)
    assert set(keys) == set(get_method("vfh").descriptors) | {"fpfh_hue"}
    assert len(keys) == len(set(keys))


def test_views_described_for_some_methods_hold_exactly_their_keys_bit_for_bit(samples_dir: Path) -> None:
    jobs, _ = jobs_from_folders(samples_dir / "train")
    jobs = jobs[:3]
    full = describe_jobs(jobs).records
    for names in (TWO, ("orb",), ("hough", "color-hist")):
        part = describe_jobs(jobs, keys=method_descriptors(names)).records
        wanted = set(method_descriptors(names))
        for a, b in zip(full, part, strict=True):
            assert set(b.descriptors) == wanted, names
            for k in wanted:
                np.testing.assert_array_equal(a.descriptors[k], b.descriptors[k], err_msg=k)
            np.testing.assert_array_equal(a.cloud, b.cloud)
            np.testing.assert_array_equal(a.size, b.size)


def test_training_for_two_methods_stores_their_keys_and_calibration_only(tmp_path: Path,
                                                                        samples_dir: Path) -> None:
    db = tmp_path / "two.h5"
    done = train_database(samples_dir / "train", db, n_jobs=1, methods=TWO)
    assert done.methods == TWO
    stored = ModelDB(db)
    assert set(stored.load().descriptors) == set(method_descriptors(TWO))
    stats = stored.stats
    assert stats[TRAINED_METHODS] == list(TWO)
    assert "vfh_unknown" in stats and "fpfh_hue_unknown" in stats
    assert FUSED_KEY not in stats  # the combiner is fitted only when fused is trained for

    # --append with another method keeps the database's methods: old and new views alike hold every key
    more = train_database(samples_dir / "train" / "milk", db, append=True, n_jobs=1, methods=("orb",))
    assert more.methods == ("vfh", "fpfh-hue", "orb")
    views = ModelDB(db).load()
    assert set(views.descriptors) == set(method_descriptors(("vfh", "fpfh-hue", "orb")))
    n_old = done.views_added
    assert np.isnan(views.descriptors["orb"][:n_old]).all()  # the old views had no orb keypoints
    assert not np.isnan(views.descriptors["vfh"]).any()  # the new views have every old key
    assert ModelDB(db).stats[TRAINED_METHODS] == ["vfh", "fpfh-hue", "orb"]


def test_training_with_fused_fits_the_combiner(tmp_path: Path, samples_dir: Path) -> None:
    done = train_database(samples_dir / "train", tmp_path / "f.h5", n_jobs=1, methods=("vfh", "fused"))
    assert FUSED_KEY in done.stats and done.stats[TRAINED_METHODS] == ["vfh", "fused"]


def test_a_method_the_database_was_not_trained_for_is_refused_with_the_retrain_command(
        tmp_path: Path, samples_dir: Path) -> None:
    db = tmp_path / "two.h5"
    train_database(samples_dir / "train", db, n_jobs=1, methods=TWO)
    with pytest.raises(InputError, match=r"no orb descriptors, which --method orb needs; re-train it with "
                                         r"`kinrec train --methods vfh,fpfh-hue,orb`"):
        get_method("orb").check_models(ModelDB(db).load(descriptors=("orb",)), db)
    # color-hist's key (hs_hist) is stored for vfh, but its threshold was never calibrated
    with pytest.raises(InputError, match=r"trained for --methods vfh,fpfh-hue, without the calibration of "
                                         r"--method color-hist; re-train it with `kinrec train --methods "
                                         r"vfh,fpfh-hue,color-hist`"):
        get_method("color-hist").check_models(ModelDB(db).load(), db)
    for name in TWO:
        get_method(name).check_models(ModelDB(db).load(), db)


def test_every_method_is_the_default(tmp_path: Path, samples_dir: Path) -> None:
    done = train_database(samples_dir / "train" / "milk", tmp_path / "all.h5", n_jobs=1)
    assert done.methods is None and TRAINED_METHODS not in done.stats
    stored = set(ModelDB(tmp_path / "all.h5").load().descriptors)
    assert stored == set(descriptor_keys()) == set(method_descriptors(method_names()))
