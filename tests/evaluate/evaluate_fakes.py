"""A tiny fake recogniser and synthetic datasets for the evaluation tests.

Each object's identity is its colour: the fake ``describe_view`` stores the mean colour, the fake
recogniser segments a scene by its ``label`` field (label // 10 >= 2 is an object, as in mOSD) and names
each segment after the nearest model colour, ``unknown`` beyond ``REJECT``. So which names come out
right or wrong is set by the colours the tests choose, and the expected figures can be counted by hand.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

from kinrec.db.views import ViewRecord
from kinrec.frame import Frame
from kinrec.recognize.detection import UNKNOWN, Detection, Hypothesis

REJECT = 40.0  # colour distance beyond which the fake calls an object unknown


def fake_describe(frame: Frame, *, name: str, category: str, color: str, source: str, table, options):
    pts = frame.dropna()
    return ViewRecord(name=name, category=category, color=color,
                      descriptors={"rgb": pts.colors.astype(np.float32).mean(axis=0)},
                      cloud=pts.points[:5], centroid=pts.points.astype(np.float64).mean(axis=0),
                      size=np.zeros(3), n_points=len(pts), source=source)


@dataclass
class FakeResult:
    detections: list
    segmentation: object = None
    ms: dict = field(default_factory=dict)


class FakeRecognizer:
    def __init__(self, records: list[ViewRecord]) -> None:
        self.names = np.array([r.name for r in records])
        self.colors = np.array([r.descriptors["rgb"] for r in records], dtype=np.float64)

    def _name(self, colors: np.ndarray, index: int, indices: np.ndarray, frame: Frame) -> Detection:
        d = np.linalg.norm(self.colors - colors.astype(np.float64).mean(axis=0), axis=1)
        best = int(np.argmin(d))
        name = str(self.names[best]) if d[best] <= REJECT else UNKNOWN
        pts = frame.points[indices].astype(np.float64)
        det = Detection(index=index, name=name, distance=float(d[best]),
                        confidence=1.0 / (1.0 + d[best] / 10), centroid=pts.mean(axis=0), indices=indices,
                        hypotheses=[Hypothesis(str(self.names[best]), "", "", best, float(d[best]))])
        if frame.shape is not None:
            mask = np.zeros(len(frame), bool)
            mask[indices] = True
            det.mask = mask.reshape(frame.shape)
        return det

    def recognize(self, frame: Frame, *, segmentation=None, segment: bool = True) -> FakeResult:
        if segmentation is not None:
            groups = [(o.index, o.indices) for o in segmentation.objects]
        elif not segment:
            groups = [(0, np.flatnonzero(frame.finite_mask))]
        else:
            obj = np.where(frame.finite_mask, frame.labels // 10, 0)
            ids = sorted(set(obj[obj >= 2].tolist()))
            groups = [(i, np.flatnonzero(obj == g)) for i, g in enumerate(ids)]
        dets = [self._name(frame.colors[idx], i, idx, frame) for i, idx in groups]
        return FakeResult(dets, segmentation, {"segment": 1.0, "recognize": 2.0, "total": 3.0})


def fake_recognition():
    """The runner's ``recognition`` parameter: views described by mean colour, named by the nearest."""
    from kinrec.evaluate.runner import Recognition

    return Recognition(describe=fake_describe, build_models=lambda records, options: list(records),
                       recognizer=lambda models, options: FakeRecognizer(models))


def install(monkeypatch: pytest.MonkeyPatch) -> None:
    """Make ``kinrec evaluate`` (the CLI, which has no recognition parameter) use the fakes: the
    runner's one public seam, its default ``Recognition``."""
    from kinrec.evaluate import runner

    monkeypatch.setattr(runner, "registry_recognition", fake_recognition)


def write_pcd(path: Path, points: np.ndarray, colors: np.ndarray, labels: np.ndarray | None = None,
              shape: tuple[int, int] | None = None) -> Path:
    """An ASCII PCD (x y z rgba [label]), organised when ``shape`` is given."""
    h, w = shape if shape else (1, len(points))
    fields = "x y z rgba" + (" label" if labels is not None else "")
    n = len(fields.split())
    rgba = (255 << 24) | (colors[:, 0].astype(np.uint32) << 16) | (colors[:, 1].astype(np.uint32) << 8) \
        | colors[:, 2].astype(np.uint32)
    lines = ["# .PCD v0.7", "VERSION 0.7", f"FIELDS {fields}", "SIZE " + " ".join(["4"] * n),
             "TYPE F F F U" + (" I" if labels is not None else ""), "COUNT " + " ".join(["1"] * n),
             f"WIDTH {w}", f"HEIGHT {h}", "VIEWPOINT 0 0 0 1 0 0 0", f"POINTS {len(points)}", "DATA ascii"]
    for i, p in enumerate(points):
        row = [("nan" if not np.isfinite(v) else f"{v:.5f}") for v in p] + [str(int(rgba[i]))]
        if labels is not None:
            row.append(str(int(labels[i])))
        lines.append(" ".join(row))
    path.write_text("\n".join(lines) + "\n")
    return path


# Colours of the objects: "b1" and "b2" are close, so the fake confuses them sometimes.
COLORS = {"red_box": (200, 30, 30), "green_can": (30, 200, 30), "blue_mug": (30, 30, 200),
          "grey_a": (120, 120, 120), "grey_b": (135, 135, 135)}


def make_scene(path: Path, objects: list[tuple[str, tuple[int, int, int], int, float]], w: int = 16,
               h: int = 12) -> list[int]:
    """An organised scene: the table (label 1) at the bottom rows, then object k (label 20 + 10k) a
    block of columns with the given colour at depth z; returns the object labels."""
    pts = np.zeros((h, w, 3), np.float32)
    cols = np.full((h, w, 3), 90, np.uint8)
    lab = np.zeros((h, w), np.int32)
    vs, us = np.mgrid[0:h, 0:w]
    pts[..., 0] = (us - w / 2) * 0.01
    pts[..., 1] = (vs - h / 2) * 0.01
    pts[..., 2] = 1.0
    lab[h - 3:, :] = 1
    labels = []
    width = max(2, w // max(1, len(objects)) - 1)
    for k, (_, color, _, z) in enumerate(objects):
        u0 = k * (width + 1)
        sel = (slice(1, h - 3), slice(u0, u0 + width))
        lab[sel] = 20 + 10 * k
        cols[sel] = color
        pts[sel + (slice(2, 3),)] = z
        labels.append(20 + 10 * k)
    pts[0, 0] = np.nan  # an invalid reading
    lab[0, 0] = 0
    write_pcd(path, pts.reshape(-1, 3), cols.reshape(-1, 3), lab.ravel(), (h, w))
    return labels


def make_scene_dataset(root: Path, scenes: dict[str, list[tuple[str, tuple[int, int, int], float]]]) -> Path:
    """Scenes (stem -> [(name, colour, depth)]) in root/scenes with root/groundtruth_scenes.json."""
    folder = root / "scenes"
    folder.mkdir(parents=True)
    gt: dict = {"scenes": {}}
    for stem, objs in scenes.items():
        labels = make_scene(folder / f"{stem}.pcd", [(n, c, 0, z) for n, c, z in objs])
        gt["scenes"][stem] = {"objects": [{"name": n, "category": n.split("_")[-1], "mask_labels": [lab],
                                           "visibility": "full" if i == 0 else "partial"}
                                          for i, ((n, _, _), lab) in enumerate(zip(objs, labels))],
                              "table_labels": [1]}
    (root / "groundtruth_scenes.json").write_text(json.dumps(gt))
    return folder


def make_view_dataset(root: Path, views: dict[str, list[tuple[int, int, int]]], z: float = 0.9) -> Path:
    """Views (object -> colours of its views, in file-name order) as unorganised PCDs, plus a
    ``*_vfh.pcd`` that is not a view and a file without x y z."""
    rng = np.random.default_rng(0)
    for obj, colors in views.items():
        d = root / obj
        d.mkdir(parents=True)
        for i, c in enumerate(colors):
            pts = rng.normal([0, 0, z], 0.02, size=(30, 3)).astype(np.float32)
            write_pcd(d / f"{1000 + i}_cluster_0_nxyz.pcd", pts, np.tile(np.array(c, np.uint8), (30, 1)))
        (d / "1000_cluster_0_nxyz_vfh.pcd").write_text("not a view")
    (root / next(iter(views)) / "zzz_broken.pcd").write_text(
        "VERSION 0.7\nFIELDS vfh\nSIZE 4\nTYPE F\nCOUNT 1\nWIDTH 1\nHEIGHT 1\nPOINTS 1\nDATA ascii\n1\n")
    return root
