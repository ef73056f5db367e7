"""Speed-ups keep the output: fixed renders equal the first round's code's output, stored in
``tests/render/data/render_reference.npz`` (made at 14:55 on 2026-12-17 by the renderer and noise
model of main at that time; a mug view on its turntable and a book and a can on the textured table,
160 x 120, exact and with the Kinect model under seed (7, 1)). The colour noise's generator changed
since (see the test)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from kinrec.frame import Intrinsics
from kinrec.render.models import parametric_model, table_plane, turntable
from kinrec.render.noise import KinectNoise, apply_kinect_noise
from kinrec.render.raycast import MeshScene, PlacedMesh, look_at
from kinrec.render.views import ring_viewpoints

REFERENCE = Path(__file__).parent / "data" / "render_reference.npz"
INTR = Intrinsics().scaled(160, 120)


def _yaw(x: float, y: float, angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0, x], [s, c, 0, y], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def _case(key: str) -> tuple[list[PlacedMesh], np.ndarray]:
    if key == "view":
        mug = parametric_model("mug")
        cam = ring_viewpoints(3, (30.0, 45.0, 60.0), 0.8, (0, 0, mug.height / 2))[1].cam_pose
        return [PlacedMesh(mug, np.eye(4)), PlacedMesh(turntable(), np.eye(4))], cam
    placed = [PlacedMesh(parametric_model("book"), _yaw(-0.1, 0.05, 0.4)),
              PlacedMesh(parametric_model("can"), _yaw(0.12, -0.05, 1.0)), PlacedMesh(table_plane(), np.eye(4))]
    return placed, look_at(np.array([0.6, -0.5, 0.55]), np.array([0.0, 0.0, 0.05]))


@pytest.mark.parametrize("key", ["view", "scene"])
def test_render_and_noise_equal_the_reference(key):
    ref = np.load(REFERENCE)
    placed, cam = _case(key)
    r = MeshScene(placed).render(cam, INTR)
    depth, rgb = apply_kinect_noise(r.depth, r.rgb, r.cos_incidence, np.random.default_rng([7, 1]))
    assert np.array_equal(r.instance, ref[f"{key}_instance"])
    # exact to float precision (rays in a pixel window differ in the last bit; more on grazing
    # surfaces), colours within one grey level
    assert np.allclose(r.depth, ref[f"{key}_depth"], rtol=0, atol=2e-5)
    assert np.abs(r.rgb.astype(int) - ref[f"{key}_rgb"]).max() <= 1
    assert np.allclose(r.cos_incidence, ref[f"{key}_cos"], rtol=0, atol=1e-5)
    # the noisy depth draws the same random numbers in the same order: the same readings
    same = np.abs(depth - ref[f"{key}_noisy_depth"]) <= 1e-6
    assert same.mean() >= 0.999
    # The colour noise comes from OpenCV's generator since 2026-12-17 (not numpy's, as the reference's
    # did): the same blur, and both noises of the model's 2 grey levels around it, unbiased.
    _, blurred = apply_kinect_noise(r.depth, r.rgb, r.cos_incidence, np.random.default_rng([7, 1]),
                                    KinectNoise(color_noise=0.0))
    inside = (blurred > 10) & (blurred < 245)  # away from the clipping at 0 and 255
    for noisy in (rgb, ref[f"{key}_noisy_rgb"]):
        residual = noisy.astype(float)[inside] - blurred[inside]
        assert 1.8 <= residual.std() <= 2.3 and abs(residual.mean()) < 0.1
    assert not np.array_equal(rgb, blurred)
    assert (r.instance > 0).mean() > 0.2 and (depth > 0).mean() > 0.2  # something was seen
