"""One typed configuration per recognition pipeline, with the papers' defaults and why.

Override from a TOML file (``[vfh]`` with its nested ``[vfh.verification]``, ``[fpfh_hue]``,
``[describe]``) or the command line; see ``kinrec.config.load_config``. Which table belongs to which
``--method`` is in the registry (``kinrec.recognize.registry``).
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class DescribeConfig:
    """How a view (training or scene object) is described. Shared by both pipelines so that
    the database and the queries always agree."""

    describe_voxel: float = 0.004
    """Voxel (m) the object is reduced to before normals and VFH/CRH (0: full resolution). Evens out
    density (near objects are dense) and keeps normals fast; colours always use every point."""
    normal_radius: float = 0.015
    """Normal estimation radius (m): PCL's VFH tutorial and the reference data use 1.5 cm."""
    binning: str = "paper"
    """VFH binning: ``paper`` (Rusu et al. 2010) or ``pcl`` (PCL >= 1.10.1)."""
    voxel: float = 0.005
    """Voxel (m) of the stored view cloud used for ICP and verification (grasping paper: 5 mm)."""
    value_threshold: float = 0.15
    """Hue histograms skip points darker than this V in [0, 1] (RoboCup thesis: black is noise)."""


@dataclass(frozen=True)
class VerificationConfig:
    """Weights of the global hypothesis verification cost (Aldoma et al. 2012,
    ``kinrec.recognize.verification``); PCL's tutorial values where it has them. The inlier distance
    eps is ``VfhConfig.inlier_distance``, shared with the ICP fit score."""

    outlier_weight: float = 0.6
    """lam per model outlier, relative to one explained point. PCL's tutorial uses 3 on full models;
    against a single training view ~20 deg away many model points are legitimately unseen."""
    clutter_weight: float = 0.5
    """Weight of an unexplained scene point within ``clutter_radius`` of an active model."""
    clutter_radius: float = 0.03
    """PCL tutorial: 3 cm."""
    occlusion_tolerance: float = 0.01
    """A model point more than this (m) behind the observed surface is occluded, not an outlier
    (PCL tutorial: 1 cm)."""
    hypothesis_cost: float = 5.0
    """Cost of activating a hypothesis, in explained points."""


@dataclass(frozen=True)
class VfhConfig:
    """The ``vfh`` pipeline (Aldoma/Rusu grasping paper): VFH kNN, CRH roll, ICP, size
    constraints, hypothesis verification, then H-S colour matching within the category.
    TOML: ``[vfh]``, verification weights in ``[vfh.verification]``."""

    k: int = 5
    """kNN neighbours (grasping paper: 5)."""
    category_rule: bool = True
    """When the first k-1 neighbours share one category, the k-th is the nearest of another."""
    candidates_per_object: int = 1
    """Views of each object (nearest by chi-square) that the geometric stages refine. kinrec adds
    these to the k neighbours because a test view ~20 deg from every training view is often
    not among the k nearest of its own object (PCL's recogniser fails there)."""
    max_objects: int = 3
    """The nearest views of this many distinct objects join the candidates."""
    icp_views: int = 4
    """Candidate views (best by their CRH-rolled coarse fit) refined by ICP."""
    icp_points: int = 300
    """Model points used by the coarse fit and ICP (evenly subsampled 5 mm voxels): speed."""
    accept_distance: float | None = None
    """Chi-square below which kNN alone is accepted (grasping paper: 40). None: calibrated."""
    reject_distance: float | None = None
    """Chi-square above which the object is unknown outright (grasping paper: 200). None: calibrated."""
    roll_candidates: int = 5
    """CRH roll hypotheses per candidate (PCL CRHAlignment: at most 5, peaks >= 0.8 of max)."""
    icp_iterations: int = 30
    """ICP iterations (the references: 30)."""
    icp_max_correspondence: float = 0.015
    """ICP correspondence distance (m) (the references: 1.5 cm)."""
    inlier_distance: float = 0.01
    """A point is explained when a point of the other cloud lies within this (m): ~3x the Kinect
    depth step at 1 m. Used by the CRH coarse fit, the ICP fit score and verification (its eps; PCL's
    tutorial 5 mm, kinrec 1 cm for Kinect noise at ~1 m on 5 mm voxels)."""
    size_tolerance: float = 0.35
    """Size constraint: the object's width and height may exceed the model view's by at most this
    fraction (smaller is allowed: occlusion)."""
    min_fit: float = 0.35
    """Hypotheses whose symmetric inlier score is below this are dropped before verification."""
    verify: bool = True
    """Run global hypothesis verification over the scene (Aldoma et al. 2012)."""
    verification: VerificationConfig = field(default_factory=VerificationConfig)
    """The verification cost's weights (TOML ``[vfh.verification]``)."""
    color_weight: float = 0.5
    """Weight of the H-S colour similarity when ranking instances of the recognised category."""
    unknown_confidence: float = 0.6
    """Objects whose confidence (colour similarity and geometric fit, see ``color_weight``) is below
    this are ``unknown``. 0.6: every correct name on the mOSD learn scenes (leave one scene out)
    scored above it, and a third of the wrong ones below."""


@dataclass(frozen=True)
class FpfhHueConfig:
    """The ``fpfh-hue`` pipeline (RoboCup@Home thesis): 255-bin feature, chi-square kNN, threshold.
    TOML: ``[fpfh_hue]``."""

    k: int = 1
    """Hypotheses (neighbours) reported; the name is the nearest view's."""
    unknown_distance: float | None = None
    """Chi-square above which an object is unknown (thesis: correct ~20-30, wrong ~50, unknown ~98).
    None: calibrated from the database (the leave-one-view-out F1 maximum, ``calibration.f1_threshold``)."""
