"""Descriptors of kinrec, as pure functions over arrays, each exact to PCL 1.13 where PCL has one.

- ``normals``: ``estimate_normals`` (``pcl::NormalEstimation``), ``organized_normals`` (pixel windows).
- ``vfh``: the Viewpoint Feature Histogram (``pcl::VFHEstimation``), paper or PCL 1.13 binning.
- ``crh``: the Camera Roll Histogram (``pcl::CRHEstimation``) and roll alignment (``CRHAlignment``).
- ``fpfh``: per-point FPFH (``pcl::FPFHEstimation``) and its mean over a view.
- ``fpfh_hue``: VFH shape bins + saturation-weighted hue histogram (RoboCup@Home thesis).
- ``color``: OpenCV hue-saturation histograms and their comparison.
- ``distance``: the chi-square distance of PCL's VFH tutorial / FLANN.
"""

from kinrec.features.color import compare_hs, hs_histogram
from kinrec.features.crh import (
    camera_axis_rotation,
    crh,
    crh_roll_candidates,
    roll_correlation,
    roll_transform,
)
from kinrec.features.distance import chi_square, chi_square_many
from kinrec.features.fpfh import FPFH_SIZE, fpfh, fpfh_mean, spfh
from kinrec.features.fpfh_hue import FPFH_HUE_SIZE, fpfh_hue, hue_histogram, rgb_to_hsv
from kinrec.features.normals import estimate_normals, organized_normals, radius_pairs
from kinrec.features.vfh import VFH_SIZE, centroid_f32, vfh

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
