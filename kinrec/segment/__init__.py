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
  An unorganised frame is first put back on its pixel grid (stored pixels, known intrinsics or a
  pinhole fit of the points, ``kinrec.segment.grid``; ``Segmentation.path`` = "projected"); when no
  grid can be known it falls back to ``"plane"`` (``path`` = "unorganised").
"""

from __future__ import annotations

from kinrec.frame import Frame
from kinrec.segment import timing
from kinrec.segment.config import SegmentConfig
from kinrec.segment.types import Projection, SceneObject, Segmentation, TablePlane

METHODS = ("auto", "plane", "tables")

__all__ = ["METHODS", "Projection", "SceneObject", "SegmentConfig", "Segmentation", "TablePlane", "segment"]


def segment(frame: Frame, method: str = "auto", config: SegmentConfig | None = None) -> Segmentation:
    """Segment one frame into tables and objects.

    frame: a ``Frame`` (organised or not; NaN points allowed). ``frame.labels`` is never read.
    method: "auto", "plane" or "tables". config: parameters (``SegmentConfig()`` defaults).
    Returns a ``Segmentation`` with objects largest first and ``ms`` per stage (plus ``total``).
    """
    cfg = SegmentConfig() if config is None else config
    path = "organised" if frame.is_organized else "unorganised"
    if method == "plane":
        from kinrec.segment.plane import segment_plane

        seg = segment_plane(frame, cfg)
    elif method == "tables":
        from kinrec.segment.tables import segment_tables

        seg = segment_tables(frame, cfg)
    elif method == "auto":
        from kinrec.segment.region import segment_regions

        if frame.is_organized:
            seg = segment_regions(frame, cfg)
        else:  # the region growing needs the pixel grid: put the points back on it if it can be known
            from kinrec.segment.grid import project_to_grid, unproject_segmentation

            t0 = timing.CLOCK()
            projection = project_to_grid(frame)
            fit_ms = (timing.CLOCK() - t0) * 1e3
            if projection is not None:
                seg = unproject_segmentation(frame, projection, cfg)
            else:
                from kinrec.segment.plane import segment_plane

                seg = segment_plane(frame, cfg)
                seg.method = "auto"
            # The grid search (pinhole fit, z-buffer) is part of the frame's time.
            seg.ms["project"] = seg.ms.get("project", 0.0) + fit_ms
            seg.ms["total"] = seg.ms.get("total", 0.0) + fit_ms
            if projection is not None:
                return seg
    else:
        raise ValueError(f"unknown segmentation method {method!r}; choose from {', '.join(METHODS)}")
    seg.path = path
    return seg
