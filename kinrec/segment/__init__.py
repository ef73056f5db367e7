"""Table-top segmentation: find the tables in a frame and the objects standing on them.

    from kinrec.io.pcd import read_pcd
    from kinrec.segment import segment
    seg = segment(read_pcd("scene.pcd"))            # method="auto"
    for obj in seg.objects:                         # largest first, obj.index = rank
        print(obj.index, obj.n_points, obj.size)

Methods:
- ``"plane"``: PCL's dominant-plane pipeline (RANSAC plane, convex hull, prism, Euclidean clusters).
- ``"tables"``: the RoboCup thesis' table detector (horizontal-normal clusters, several tables, objects by
  2-D clustering over each table).
- ``"auto"``: kinrec's own for organised frames: the table removed, then region growing on the pixel
  grid that stops at depth jumps, creases and concave edges, with pieces of one object re-joined.
  Unorganised frames fall back to ``"plane"``.
"""

from __future__ import annotations

from kinrec.frame import Frame
from kinrec.segment.config import SegmentConfig
from kinrec.segment.types import SceneObject, Segmentation, TablePlane

METHODS = ("auto", "plane", "tables")

__all__ = ["METHODS", "SceneObject", "SegmentConfig", "Segmentation", "TablePlane", "segment"]


def segment(frame: Frame, method: str = "auto", config: SegmentConfig | None = None) -> Segmentation:
    """Segment one frame into tables and objects.

    frame: a ``Frame`` (organised or not; NaN points allowed). ``frame.labels`` is never read.
    method: "auto", "plane" or "tables". config: parameters (``SegmentConfig()`` defaults).
    Returns a ``Segmentation`` with objects largest first and ``ms`` per stage (plus ``total``).
    """
    cfg = SegmentConfig() if config is None else config
    if method == "plane":
        from kinrec.segment.plane import segment_plane

        return segment_plane(frame, cfg)
    if method == "tables":
        from kinrec.segment.tables import segment_tables

        return segment_tables(frame, cfg)
    if method == "auto":
        if not frame.is_organized:  # the region growing needs the pixel grid
            from kinrec.segment.plane import segment_plane

            seg = segment_plane(frame, cfg)
            seg.method = "auto"
            return seg
        from kinrec.segment.region import segment_regions

        return segment_regions(frame, cfg)
    raise ValueError(f"unknown segmentation method {method!r}; choose from {', '.join(METHODS)}")
