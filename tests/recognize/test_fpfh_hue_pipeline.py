"""The ``fpfh-hue`` pipeline (recognize/fpfh_hue.py) end to end on the samples: train a small
database from ``samples/train``, recognise PCL's real table scene."""

from __future__ import annotations

import numpy as np
import pytest

from kinrec.recognize import FpfhHueConfig, FpfhHuePipeline, get_method, make_recognizer


def _milk_first(dets, models):
    """The detections, the one nearest the milk carton's training view first."""
    milk = models.centroids[list(models.names).index("milk")]
    return sorted(dets, key=lambda d: float(np.linalg.norm(d.centroid - milk)))


def test_registered_with_its_descriptor_and_calibration(models) -> None:
    method = get_method("fpfh-hue")
    assert method.pipeline is FpfhHuePipeline and method.config is FpfhHueConfig
    assert method.table == "fpfh_hue" and method.descriptors == ("fpfh_hue",)
    stats = method.calibrate(models)
    assert stats["fpfh_hue_unknown"] == models.stats["fpfh_hue_unknown"]
    # the thesis' picture: known matches nearer than the threshold, the other objects' beyond it
    assert stats["fpfh_hue_known_median"] < stats["fpfh_hue_unknown"]
    assert np.isfinite(stats["fpfh_hue_unknown_balanced"])


def test_names_the_milk_carton_and_rejects_the_bottles(models, scene) -> None:
    result = make_recognizer("fpfh-hue", models).recognize(scene)
    dets = _milk_first(result.detections, models)
    assert len(dets) == 3  # milk carton, detergent, bleach (segmented by the default segmenter)
    threshold = models.stats["fpfh_hue_unknown"]
    milk, others = dets[0], dets[1:]
    # the milk view was cut from this very scene: nearly the same feature
    assert milk.name == "milk" and milk.distance < 5 and milk.confidence > 0.9
    assert all(not d.known and d.distance > threshold for d in others)
    for d in dets:
        assert d.confidence == pytest.approx(threshold / (threshold + d.distance))
        assert len(d.hypotheses) == 1 and d.hypotheses[0].distance == pytest.approx(d.distance)
        assert d.pose is None and d.index is not None and d.mask is not None


def test_config_sets_hypotheses_and_threshold(models, scene) -> None:
    dets = _milk_first(make_recognizer("fpfh-hue", models, FpfhHueConfig(k=3)).recognize(scene).detections,
                       models)
    for d in dets:
        names = [h.name for h in d.hypotheses]
        assert len(names) == 3 == len(set(names))  # one hypothesis per object, nearest first
        assert [h.distance for h in d.hypotheses] == sorted(h.distance for h in d.hypotheses)
    strict = make_recognizer("fpfh-hue", models, FpfhHueConfig(unknown_distance=0.0)).recognize(scene)
    assert not any(d.known for d in strict.detections)  # nothing is nearer than 0
    loose = make_recognizer("fpfh-hue", models, FpfhHueConfig(unknown_distance=1e6)).recognize(scene)
    assert all(d.known for d in loose.detections)
