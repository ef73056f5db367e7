"""Kinect-like renders of meshes and synthetic table scenes with exact ground truth (``kinrec render``).

Stage rank of ``kinrec.io``: it uses only ``kinrec.frame``, ``kinrec.errors``, ``kinrec.geometry`` and
``kinrec.io``. Formats, noise model and sources: ``docs/render.md``.

    render_views(model_or_mesh("mug"), "views/")          # a training dataset for kinrec train
    render_scenes([parametric_model(n) for n in ("box", "can")], "scenes/", count=20, clutter="high")
"""

from __future__ import annotations

from kinrec.render.mesh import MeshModel, load_mesh
from kinrec.render.models import PARAMETRIC_MODELS, model_or_mesh, parametric_model, table_plane, turntable
from kinrec.render.noise import KinectNoise, apply_kinect_noise, quantise_depth
from kinrec.render.output import bop_pose, pose_from_bop
from kinrec.render.raycast import MeshScene, PlacedMesh, RenderResult, look_at
from kinrec.render.scenes import SceneConfig, object_label, render_scene, render_scenes
from kinrec.render.views import ViewSet, render_views, ring_viewpoints, sphere_viewpoints

__all__ = [
    "PARAMETRIC_MODELS", "KinectNoise", "MeshModel", "MeshScene", "PlacedMesh", "RenderResult", "SceneConfig",
    "ViewSet", "apply_kinect_noise", "bop_pose", "load_mesh", "look_at", "model_or_mesh", "object_label",
    "parametric_model", "pose_from_bop", "quantise_depth", "render_scene", "render_scenes", "render_views",
    "ring_viewpoints", "sphere_viewpoints", "table_plane", "turntable",
]
