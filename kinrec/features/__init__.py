"""Descriptors of kinrec, as pure functions over arrays, each exact to PCL 1.13 where PCL has one.

The implementation modules are private (``_vfh.py``, ``_crh.py``...); import the names from here,
like ``skimage.feature``: ``from kinrec.features import vfh``.

- Normals: ``estimate_normals`` (``pcl::NormalEstimation``), ``organized_normals`` (pixel windows),
  ``radius_pairs``.
- ``vfh``: the Viewpoint Feature Histogram (``pcl::VFHEstimation``), paper or PCL 1.13 binning;
  ``centroid_f32``, ``VFH_SIZE``.
- ``crh``: the Camera Roll Histogram (``pcl::CRHEstimation``) and roll alignment (``CRHAlignment``):
  ``crh_roll_candidates``, ``roll_correlation``, ``roll_transform``, ``camera_axis_rotation``.
- ``fpfh``, ``spfh``, ``fpfh_mean``: per-point FPFH (``pcl::FPFHEstimation``) and its mean over a view.
- ``fpfh_hue``, ``hue_histogram``, ``rgb_to_hsv``: VFH shape bins + saturation-weighted hue histogram
  (RoboCup@Home thesis).
- ``hs_histogram``, ``compare_hs``: OpenCV hue-saturation histograms and their comparison.
- ``chi_square``, ``chi_square_many``: the chi-square distance of PCL's VFH tutorial / FLANN.
"""

from kinrec.features._color import compare_hs, hs_histogram
from kinrec.features._crh import (
    camera_axis_rotation,
    crh,
    crh_roll_candidates,
    roll_correlation,
    roll_transform,
)
from kinrec.features._distance import chi_square, chi_square_many
from kinrec.features._fpfh import FPFH_SIZE, fpfh, fpfh_mean, spfh
from kinrec.features._fpfh_hue import FPFH_HUE_SIZE, fpfh_hue, hue_histogram, rgb_to_hsv
from kinrec.features._normals import estimate_normals, organized_normals, radius_pairs
from kinrec.features._vfh import VFH_SIZE, centroid_f32, vfh

__all__ = [
    "FPFH_HUE_SIZE",
    "FPFH_SIZE",
    "VFH_SIZE",
    "camera_axis_rotation",
    "centroid_f32",
    "chi_square",
    "chi_square_many",
    "compare_hs",
    "crh",
    "crh_roll_candidates",
    "estimate_normals",
    "fpfh",
    "fpfh_hue",
    "fpfh_mean",
    "hs_histogram",
    "hue_histogram",
    "organized_normals",
    "radius_pairs",
    "rgb_to_hsv",
    "roll_correlation",
    "roll_transform",
    "spfh",
    "vfh",
]
