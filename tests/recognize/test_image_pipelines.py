"""The 2D / 2.5D pipelines (``hough``, ``color-hist``, ``sift``, ``orb``) on PCL's real table scene,
trained on ``samples/train`` (the milk carton of the scene and three other objects' views)."""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np
import pytest

from kinrec.db import ModelDB
from kinrec.errors import InputError
from kinrec.features import pack_keypoints, packed_size, unpack_keypoints
from kinrec.io import load_frame
from kinrec.recognize import get_method, make_recognizer, method_names
from kinrec.recognize.color_hist import ColorHistConfig
from kinrec.recognize.hough import HoughConfig, HoughDetection
from kinrec.recognize.image_object import image_object
from kinrec.recognize.keypoints import CAPACITY, KeypointConfig
from kinrec.recognize.training import describe_jobs, jobs_from_folders

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "features"))
from image_views import milk_view  # noqa: E402

SAMPLES = Path(__file__).resolve().parents[2] / "samples"
IMAGE_METHODS = ("hough", "color-hist", "sift", "orb")


@pytest.fixture(scope="module")
def results(models, scene):
    return {m: make_recognizer(m, models).recognize(scene) for m in IMAGE_METHODS}


def _milk_detection(result):
    """The detection whose object overlaps the milk carton's pixels most."""
    mask = milk_view().mask
    return max(result.detections, key=lambda d: (d.mask & mask).sum())


def test_registered_with_their_descriptors(models):
    for name in IMAGE_METHODS:
        assert name in method_names()
        method = get_method(name)
        assert all(k in models.descriptors for k in method.descriptors), name
    d = models.descriptors
    assert d["hough_spectrum"].shape == (10, 36) and d["color_spectrum"].shape == (10, 68)
    assert d["hough_contour"].shape == (10, 400)
    assert d["sift"].shape == (10, packed_size("sift", CAPACITY["sift"]))
    assert d["orb"].shape == (10, packed_size("orb", CAPACITY["orb"]))
    # every training view has keypoints (the vfh views carry no pixels: their points are projected)
    assert (d["orb"][:, 0] >= 20).all() and (d["sift"][:, 0] >= 5).all()
    assert np.allclose(d["hough_spectrum"].max(axis=1), 1.0)
    for key in ("hough_threshold", "color_hist_bhattacharyya", "color_hist_correlation"):
        assert np.isfinite(models.stats[key]), key


@pytest.mark.parametrize("method", IMAGE_METHODS)
def test_names_the_milk_and_rejects_the_unknown_bottles(results, method):
    result = results[method]
    milk = _milk_detection(result)
    assert milk.name == "milk" and 0.5 < milk.confidence <= 1.0
    assert milk.hypotheses and milk.hypotheses[0].name == "milk"
    others = [d for d in result.detections if d is not milk]
    assert others and all(d.name == "unknown" for d in others)  # detergent, bleach: not in the database
    assert "classification" in milk.ms and "projection" in milk.ms


def test_hough_output_and_rotation(results):
    # The database's milk view is this very object: w_HS ~ 1 at no rotation (modulo 180 degrees).
    milk = _milk_detection(results["hough"])
    assert isinstance(milk, HoughDetection)
    assert milk.w_hs > 0.99 and milk.w_cs > 0.99
    assert min(milk.rotation_deg, 180 - milk.rotation_deg) <= 1.0
    assert milk.w == pytest.approx(0.5 * milk.w_cs + 0.5 * milk.w_hs)
    record = milk.to_json("scene")
    assert {"w", "w_hs", "w_cs", "rotation_deg"} <= set(record)


def test_hough_config_variants(models, scene):
    # Another step re-derives the views' spectra from their stored contours; another alpha
    # re-calibrates the threshold on the database; a depth window that excludes the carton leaves
    # it without a contour.
    for cfg in (HoughConfig(step=10, points=50), HoughConfig(alpha=0.25), HoughConfig(rho_bins=8)):
        rec = make_recognizer("hough", models, cfg)
        assert _milk_detection(rec.recognize(scene)).name == "milk", cfg
    milk_depth = float(np.median(milk_view().points[:, 2]))
    far_only = make_recognizer("hough", models, HoughConfig(near=milk_depth + 0.5, alpha=0.0))
    assert _milk_detection(far_only.recognize(scene)).name == "unknown"
    cfg = get_method("hough").load_config(None, {"alpha": "0.75", "step": 10})
    assert cfg == HoughConfig(alpha=0.75, step=10)


def test_color_hist_compare_options(models, scene):
    for compare in ("correlation", "chisqr", "intersection"):
        rec = make_recognizer("color-hist", models, ColorHistConfig(compare=compare))
        assert _milk_detection(rec.recognize(scene)).hypotheses[0].name == "milk", compare
    with pytest.raises(InputError, match="compare"):
        make_recognizer("color-hist", models, ColorHistConfig(compare="emd"))


def test_keypoint_acceptance_threshold(models, scene):
    strict = make_recognizer("orb", models, KeypointConfig(min_inliers=10_000))
    milk = _milk_detection(strict.recognize(scene))
    assert milk.name == "unknown" and milk.hypotheses[0].name == "milk"


def test_database_round_trip(models, tmp_path, scene):
    jobs, _ = jobs_from_folders(SAMPLES / "train")
    db = ModelDB.create(tmp_path / "m.h5")
    db.append(describe_jobs(jobs).records, stats=models.stats)
    loaded = ModelDB(tmp_path / "m.h5").load()
    for key in ("hough_spectrum", "hough_contour", "color_spectrum", "sift", "orb"):
        np.testing.assert_array_equal(loaded.descriptors[key], models.descriptors[key])
    assert _milk_detection(make_recognizer("orb", loaded).recognize(scene)).name == "milk"


def test_missing_descriptors_are_a_clear_error(models):
    stripped = dataclasses.replace(models, descriptors={"vfh": models.descriptors["vfh"]})
    with pytest.raises(InputError, match="re-train"):
        make_recognizer("hough", stripped)


def test_packed_keypoints_round_trip():
    view = milk_view()
    from kinrec.features import detect_keypoints

    for kind in ("sift", "orb"):
        xy, desc = detect_keypoints(view.gray, view.mask, kind)
        row = pack_keypoints(xy, desc, kind, 50)
        assert row.shape == (packed_size(kind, 50),) and row.dtype == np.float32
        xy2, desc2 = unpack_keypoints(row, kind)
        assert np.array_equal(xy2, xy[:50]) and np.array_equal(desc2, desc[:50]) and desc2.dtype == desc.dtype
        empty = unpack_keypoints(pack_keypoints(xy[:0], desc[:0], kind, 5), kind)
        assert empty[0].shape == (0, 2)
        with pytest.raises(ValueError):
            unpack_keypoints(row[:-1], kind)


def test_image_object_of_organised_and_unorganised_frames(scene):
    view = milk_view()
    idx = np.flatnonzero(view.mask.ravel())
    organised = image_object(scene, idx)
    assert np.array_equal(organised.mask, view.mask)
    assert (organised.gray[~view.mask] == 0).all() and organised.gray[view.mask].mean() > 50
    # The same object cut out (unorganised, with its pixels) and as a bare cloud (projected).
    cut = image_object(scene.select(idx), close_px=0)
    assert np.array_equal(cut.mask, view.mask) and np.array_equal(cut.gray, organised.gray)
    closed = image_object(scene.select(idx)).mask  # the default close only adds pixels
    assert (closed >= view.mask).all() and closed.sum() < 1.02 * view.mask.sum()
    bare = scene.select(idx)
    bare.pixels = None
    projected = image_object(bare, close_px=0)
    assert np.array_equal(projected.mask, view.mask)


def test_describe_spectra_of_views(scene):
    from kinrec.recognize.hough import describe_spectrum

    # the segmented view file; the whole scene (its nearest object); a depth window around the carton
    view = load_frame(SAMPLES / "train" / "milk" / "milk_color.pcd")
    hs = describe_spectrum(view, "hough-spectrum")
    assert len(hs["values"]) == 36 and max(hs["values"]) == 1.0 and hs["n_pixels"] >= 13704
    cs = describe_spectrum(view, "color-spectrum")
    assert len(cs["values"]) == 68 and sum(cs["values"]) == pytest.approx(3.0, abs=1e-4)
    assert len(describe_spectrum(view, "hough-spectrum", step=10, points=50)["values"]) == 18
    z = float(np.median(milk_view().points[:, 2]))
    windowed = describe_spectrum(scene, "hough-spectrum", near=z - 0.06, far=z + 0.06)
    assert windowed["n_pixels"] > 5000
    with pytest.raises(InputError, match="window"):
        describe_spectrum(scene, "hough-spectrum", near=20.0)
    with pytest.raises(InputError):
        describe_spectrum(view, "vfh")


def test_color_hist_threshold_is_open_set():
    from kinrec.recognize.color_hist import open_set_threshold, view_scenes

    # four objects, each seen in two scenes: a view is near its twin, far from the other objects
    rng = np.random.default_rng(0)
    base = rng.random((4, 960)) ** 4
    hists = np.concatenate([base + 0.02 * rng.random((4, 960)), base + 0.02 * rng.random((4, 960))])
    hists = (hists / hists.sum(axis=1, keepdims=True)).astype(np.float32)
    names = np.array(list("abcd") * 2)
    scenes = view_scenes(np.array([f"s{k // 4}.pcd#[{k}]" for k in range(8)]))
    assert list(scenes[:2]) == ["s0.pcd", "s0.pcd"]
    from kinrec.features import compare_hist_many

    d = np.stack([compare_hist_many(h, hists.astype(np.float64), "bhattacharyya") for h in hists])
    same = names[:, None] == names[None, :]
    twin = d[same & ~np.eye(8, dtype=bool)].max()
    other = d[~same].min()
    assert twin < other
    t = open_set_threshold(hists, names, "bhattacharyya", scenes)
    # accepts every twin, rejects every view matched only to the other objects
    assert twin <= t < other
    # a similarity: the threshold sits on the similarity's own scale, between the two groups
    s = np.stack([compare_hist_many(h, hists.astype(np.float64), "correlation") for h in hists])
    tc = open_set_threshold(hists, names, "correlation", scenes)
    assert s[~same].max() < tc <= s[same & ~np.eye(8, dtype=bool)].min()
