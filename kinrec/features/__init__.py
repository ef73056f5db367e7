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
- ``hs_histogram``, ``compare_hs``: OpenCV hue-saturation histograms and their comparison;
  ``interior_mask``: a mask's pixels away from its border.
- ``chi_square``, ``chi_square_many``: the chi-square distance of PCL's VFH tutorial / FLANN.
- Hough spectrum (Mateo Sanguino & Ponce Gomez): ``clean_mask``, ``mask_contour``, ``sample_contour``,
  ``theta_bins``, ``hough_transform``, ``hough_spectrum``, ``mask_hough_spectrum``,
  ``spectrum_correlation``, ``spectrum_fitness`` (w_HS and the in-plane rotation), ``fused_fitness``
  (w = alpha w_CS + (1 - alpha) w_HS); defaults ``HOUGH_STEP``, ``HOUGH_POINTS``, ``HOUGH_RHO_BINS``,
  ``HOUGH_ZERO_MEAN``.
- ``color_spectrum``, ``color_fitness``: the paper's hue-saturation-intensity colour spectrum and w_CS.
- ``compare_hist_many``, ``best_match``, ``HIGHER_IS_BETTER``: OpenCV's four histogram comparisons
  (``cv2.compareHist``) of one histogram against many (Neves et al.).
- Keypoints (Neves et al.): ``detect_keypoints`` (OpenCV SIFT / ORB inside a mask), ``ratio_matches``
  (Lowe's ratio test), ``homography_inliers`` (RANSAC), ``pack_keypoints`` / ``unpack_keypoints`` /
  ``packed_size`` (one fixed-length row per view), ``descriptor_shape``; ``keypoint_index`` /
  ``index_matches`` (one matcher over a whole database, ratio test against another object's
  nearest descriptor); defaults ``KEYPOINT_RATIO``, ``KEYPOINT_MIN_MATCHES``, ``KEYPOINT_RANSAC_PX``.
- Regions of interest: ``pixels_mask``, ``project_mask``, ``mask_box``, ``crop_roi``.
"""

from kinrec.features._color import compare_hs, hs_histogram, interior_mask
from kinrec.features._color_hist import HIGHER_IS_BETTER, best_match, compare_hist_many
from kinrec.features._color_spectrum import color_fitness, color_spectrum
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
from kinrec.features._hough import DEFAULT_POINTS as HOUGH_POINTS
from kinrec.features._hough import DEFAULT_RHO_BINS as HOUGH_RHO_BINS
from kinrec.features._hough import DEFAULT_STEP as HOUGH_STEP
from kinrec.features._hough import ZERO_MEAN as HOUGH_ZERO_MEAN
from kinrec.features._hough import (
    clean_mask,
    fused_fitness,
    hough_spectrum,
    hough_transform,
    mask_contour,
    mask_hough_spectrum,
    sample_contour,
    spectrum_correlation,
    spectrum_fitness,
    theta_bins,
)
from kinrec.features._keypoints import MIN_MATCHES as KEYPOINT_MIN_MATCHES
from kinrec.features._keypoints import RANSAC_PX as KEYPOINT_RANSAC_PX
from kinrec.features._keypoints import RATIO as KEYPOINT_RATIO
from kinrec.features._keypoints import (
    KeypointIndex,
    KeypointKind,
    descriptor_shape,
    detect_keypoints,
    homography_inliers,
    index_matches,
    keypoint_index,
    pack_keypoints,
    packed_size,
    ratio_matches,
    unpack_keypoints,
)
from kinrec.features._normals import estimate_normals, organized_normals, radius_pairs
from kinrec.features._roi import crop_roi, mask_box, pixels_mask, project_mask
from kinrec.features._vfh import VFH_SIZE, centroid_f32, vfh

__all__ = [
    "FPFH_HUE_SIZE",
    "FPFH_SIZE",
    "HIGHER_IS_BETTER",
    "HOUGH_POINTS",
    "HOUGH_RHO_BINS",
    "HOUGH_STEP",
    "HOUGH_ZERO_MEAN",
    "KEYPOINT_MIN_MATCHES",
    "KEYPOINT_RANSAC_PX",
    "KEYPOINT_RATIO",
    "VFH_SIZE",
    "KeypointIndex",
    "KeypointKind",
    "best_match",
    "camera_axis_rotation",
    "centroid_f32",
    "chi_square",
    "chi_square_many",
    "clean_mask",
    "color_fitness",
    "color_spectrum",
    "compare_hist_many",
    "compare_hs",
    "crh",
    "crh_roll_candidates",
    "crop_roi",
    "descriptor_shape",
    "detect_keypoints",
    "estimate_normals",
    "fpfh",
    "fpfh_hue",
    "fpfh_mean",
    "fused_fitness",
    "homography_inliers",
    "hough_spectrum",
    "hough_transform",
    "hs_histogram",
    "hue_histogram",
    "index_matches",
    "interior_mask",
    "keypoint_index",
    "mask_box",
    "mask_contour",
    "mask_hough_spectrum",
    "organized_normals",
    "pack_keypoints",
    "packed_size",
    "pixels_mask",
    "project_mask",
    "radius_pairs",
    "ratio_matches",
    "rgb_to_hsv",
    "roll_correlation",
    "roll_transform",
    "sample_contour",
    "spectrum_correlation",
    "spectrum_fitness",
    "spfh",
    "theta_bins",
    "unpack_keypoints",
    "vfh",
]
