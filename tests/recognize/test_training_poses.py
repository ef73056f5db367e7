"""Training views keep the object's pose when the dataset knows it (rendered views' _pose.json), so
that evaluate can report pose errors of what they name."""

from __future__ import annotations

import numpy as np

from kinrec.recognize.training import describe_jobs, jobs_from_folders
from kinrec.render.models import parametric_model
from kinrec.render.output import view_pose
from kinrec.render.views import render_views


def test_rendered_training_views_store_their_pose(tmp_path) -> None:  # noqa: ANN001
    render_views(parametric_model("can"), tmp_path / "views", views=3, seed=4)
    jobs, _ = jobs_from_folders(tmp_path / "views")
    records = describe_jobs(jobs, keys=("vfh",)).records
    assert len(records) == 3
    for rec in records:
        expected = view_pose(rec.source)
        assert expected is not None and rec.pose is not None
        np.testing.assert_array_equal(rec.pose, expected)
    assert len({rec.pose.tobytes() for rec in records}) == 3  # three different views
