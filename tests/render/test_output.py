"""Rendered views' pose files read back (``view_pose``): the pose written, None without a file, one
line naming the file for a broken one."""

from __future__ import annotations

import numpy as np
import pytest

from kinrec.errors import InputError
from kinrec.frame import Intrinsics
from kinrec.geometry import rigid_inverse
from kinrec.render.models import parametric_model
from kinrec.render.output import view_pose
from kinrec.render.views import render_views, ring_viewpoints


def test_view_pose_reads_what_render_views_wrote(tmp_path):
    can = parametric_model("can")
    vs = render_views(can, tmp_path, views=3, intrinsics=Intrinsics().scaled(160, 120), jobs=1)
    cams = ring_viewpoints(3, (30.0, 45.0, 60.0), 0.8, (0, 0, can.height / 2))
    for stem, cam in zip(vs.stems, cams):
        for suffix in ("_rgb.png", "_depth.png"):
            pose = view_pose(vs.folder / f"{stem}{suffix}")
            assert pose is not None and np.allclose(pose, rigid_inverse(cam.cam_pose), atol=1e-6)
    assert view_pose(tmp_path / "elsewhere" / "view_000_rgb.png") is None
    (vs.folder / "view_000_pose.json").write_text("{not json")
    with pytest.raises(InputError, match="view_000_pose.json"):
        view_pose(vs.folder / "view_000_rgb.png")
