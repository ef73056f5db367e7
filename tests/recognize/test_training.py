"""Training views from annotated RGB-D scenes: frame-stem keys, objects given by a mask PNG or a box
only (the table-top segmentation inside it), and what is said when no object is usable."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

from kinrec.errors import InputError
from kinrec.recognize.training import describe_jobs, find_view_jobs, jobs_from_groundtruth

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "io"))  # the io tests' synthetic writers
from rgbd_synthetic import mask_and_box_dataset  # noqa: E402


def test_mask_png_and_box_only_objects_train_from_frame_stem_keys(tmp_path):
    root = mask_and_box_dataset(tmp_path / "ds")
    jobs = jobs_from_groundtruth(root / "groundtruth.json", root)
    # Key "000001" is the pair 000001-color.png + 000001-depth.png.
    assert sorted((j.path.name, j.name) for j in jobs) == sorted(
        (f"{i:06d}-color.png", n) for i in range(3) for n in ("tall_box", "flat_box"))
    result = describe_jobs(jobs)
    assert result.skipped == []
    heights = {}
    for r in result.records:
        heights.setdefault(r.name, []).append(float(r.size[2]))
    assert heights["tall_box"] == [pytest.approx(0.16, abs=0.02)] * 3
    assert heights["flat_box"] == [pytest.approx(0.05, abs=0.02)] * 3  # the box cut the table away
    assert {r.source.split("#")[1].split("=")[0] for r in result.records} == {"mask", "bbox"}


def test_a_box_with_no_segmented_object_is_skipped_with_the_reason(tmp_path):
    root = mask_and_box_dataset(tmp_path / "ds", n_scenes=1)
    gt = json.loads((root / "groundtruth.json").read_text())
    gt["scenes"]["000000"]["objects"][1]["bbox"] = [0, 0, 4, 4]  # a corner: no object there
    (root / "groundtruth.json").write_text(json.dumps(gt))
    result = describe_jobs(jobs_from_groundtruth(root / "groundtruth.json", root))
    assert [r.name for r in result.records] == ["tall_box"]
    ((path, reason),) = result.skipped
    assert path.endswith("000000-color.png") and "no table-top object found inside the box" in reason


def test_ground_truth_without_a_usable_object_says_so(tmp_path):
    root = mask_and_box_dataset(tmp_path / "ds", n_scenes=1)
    gt = json.loads((root / "groundtruth.json").read_text())
    for obj in gt["scenes"]["000000"]["objects"]:
        obj.pop("mask", None), obj.pop("bbox", None)
        obj["centroid"] = [0.0, 0.0, 1.0]
    (root / "groundtruth.json").write_text(json.dumps(gt))
    with pytest.raises(InputError, match="none of the 2 annotated objects has mask_labels, a mask or a bbox") as exc:
        find_view_jobs(root)
    assert exc.value.path == str(root / "groundtruth.json")

    (root / "groundtruth.json").write_text(json.dumps({"scenes": {"000000": {"objects": []}}}))
    with pytest.raises(InputError, match="annotates no object to train from"):
        find_view_jobs(root)
