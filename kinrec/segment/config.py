"""``SegmentConfig``: every parameter of the three table-top segmenters, with the papers' defaults.

Overridable from a TOML file (``[segment]`` table) and the CLI through ``kinrec.config.load_config``.
Lengths are metres, angles degrees.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class SegmentConfig:
    """Parameters of ``kinrec.segment.segment`` (methods ``plane``, ``tables`` and ``auto``)."""

    # --- shared: what part of the view is the work space -------------------------------------------
    z_min: float = 0.3
    """Near passthrough limit: the Kinect v1 gives no depth closer than ~0.4-0.5 m."""
    z_max: float = 1.5
    """Far passthrough limit (PCL tutorial's 1.5 m): past it the depth step (~6.5 mm) blurs small objects."""
    height_min: float = 0.01
    """Objects start 1 cm above the table plane: below that is the table's own depth noise (PCL prism)."""
    table_warp_rounds: int = 3
    """Rounds of the table's quadric refit (``table_warp``): a warped top or a depth distortion lifts the
    far table out of the RANSAC plane's band; each round the surface is refitted to the points within
    ``plane_distance`` of the last, following the table as far as it is smooth (3: a top rising 6 cm
    over the table's length is followed; 1 already scores the same on learn). 0 = the plane only."""
    table_warp_min: float = 0.005
    """The quadric replaces the plane only where it leaves it by more than 5 mm over the table's points:
    on mOSD learn and dev it leaves it by at most 4.3 mm (the Kinect's own distortion at 0.7-1.2 m),
    and learn F1 is the same with the quadric applied from 3 mm (0.987; dev 0.960 too), so a table
    that flat keeps its plane and costs nothing more (unwarping every point costs ~3 ms)."""
    height_max: float = 0.5
    """Objects end 50 cm above the table (PCL prism): higher points are not on the table (arms, shelves)."""
    seed: int = 12345
    """RANSAC seed (PCL's fixed 12345), so that a frame always gives the same segmentation."""

    # --- "plane": the dominant-plane detector (PCL tutorial pipeline, reference section 2) ----------
    voxel_leaf: float = 0.005
    """Voxel grid leaf for plane fitting and clustering only (PCL's 5 mm); objects keep every point."""
    plane_distance: float = 0.01
    """RANSAC inlier distance to the plane (PCL's 1 cm, about 3x the Kinect depth step at 1 m)."""
    plane_iterations: int = 1000
    """RANSAC iterations at most (PCL ``SACSegmentation`` default 1000): ample for a plane holding > 30%
    of points."""
    plane_probability: float = 0.99
    """RANSAC stops once a better plane is this unlikely to exist (PCL ``SampleConsensus`` default 0.99:
    with half the points on the table, ~35 samples instead of 1000)."""
    cluster_tolerance: float = 0.02
    """Euclidean clustering distance (PCL's 2 cm): 4 voxels, bridges depth holes but not 3 cm gaps."""
    cluster_min_size: int = 100
    """Smallest object in voxels (PCL's 100 voxels of 5 mm, i.e. ~2.5 dm^2 of surface): drops noise."""
    cluster_max_size: int = 25000
    """Largest object in voxels (PCL's 25000): anything bigger is furniture, not an object."""
    fullres_distance: float = 0.02
    """A full-resolution point joins the nearest clustered voxel within this distance (= the tolerance)."""

    # --- "tables": the RoboCup thesis table detector ---------------------------------------------------
    table_voxel_leaf: float = 0.01
    """The thesis' 1 cm voxels for table detection: enough for a table, 25x fewer points than pixels."""
    table_normal_neighbours: int = 10
    """Neighbours per normal (thesis: 10 nearest) on the 1 cm voxels."""
    table_normal_angle: float = 10.0
    """A table point's normal is within 10 degrees of the table normal (thesis)."""
    table_normal: tuple[float, float, float] | None = None
    """Expected table normal in the camera frame (towards the camera); None = from the dominant plane."""
    table_cluster_tolerance: float = 0.05
    """Horizontal points closer than 5 cm form one table candidate (thesis)."""
    table_min_width: float = 0.2
    """A table candidate must be at least 20 cm across both ways (thesis): smaller flats are box tops."""
    table_min_points: int = 10
    """A table candidate holds at least 10 voxels (thesis); so does an object of the "tables" method."""
    table_ransac_iterations: int = 100
    """RANSAC iterations per table candidate (thesis: 100)."""
    table_ransac_stop: float = 0.99
    """Stop RANSAC early once 99% of the candidate's points are inliers (thesis)."""
    object_min_height: float = 0.06
    """An object is at least 6 cm high (thesis): shorter clusters are clutter or table noise."""
    object_cluster_tolerance: float = 0.05
    """2-D (on the table plane) clustering tolerance for objects over a table (thesis: 5 cm)."""
    object_max_distance: float = 1.0
    """Object points lie at most 1 m above their table (thesis: farther ones, e.g. hands during training,
    are dropped); this replaces ``height_max`` in the "tables" method."""

    # --- "auto": kinrec's organised region growing (kinrec/segment/region.py) ------------------------
    plane_subsample: int = 6
    """Every 6th pixel both ways feeds the table RANSAC (~5k points, 9 mm apart at 0.8 m: the table still
    dominates, 36x less work); the plane is then refitted to those inliers."""
    support_min_tilt: float = 15.0
    """A support's normal points at least 15 degrees towards the image's top (a table or shelf floor seen by
    a camera held level or tilted down); a wall facing the camera (along the optical axis) is never the
    table. When no plane passes, the dominant one is used (a camera looking straight down at a tote)."""
    hull_margin: float = 0.0
    """Objects may stand this far (m, in the table plane) outside the convex hull of the table's visible
    points, where the table goes on under the objects that hide its far edge (mOSD's complex scenes: a
    catalogue and a box 2-11 cm past the visible table). Off (PCL's prism): learn scores the same from 0
    to 12 cm and dev 0.960 / 0.969 / 0.973 / 0.978 at 0 / 5 / 8 / 12 cm, but a wall (or a chair back) at
    the table's far edge then comes in as an object too."""
    edge_wall_depth: float = 0.025
    """An object's points, all but 5 %, reach at least 2.5 cm inside its table's hull; a group hugging
    the hull's edge is a wall standing there (a shelf bin's side, a tote's rim: within 2.0 cm in the
    synthetic shelf frames of the tests), not an object. mOSD's objects reach 6.1 cm in or more on
    learn (4.8 on dev, measured after choosing). 0 keeps every group."""
    support_candidates: int = 3
    """Planes tried one after the other for the support (table, wall, floor are the usual three)."""
    max_tables: int = 3
    """Supports looked for in one frame (a table and up to two more beside it, e.g. a side table, at other
    heights; ``further_supports``); 1 = the first support only."""
    support_max_step: float = 0.4
    """A further support (``max_tables``) lies within 40 cm above or below the first (a side table, a
    counter, a shelf board); the floor, ~70 cm under a table, is not one (its chairs and bags are not
    objects)."""
    support_min_step: float = 0.1
    """... and at least 10 cm from it: the top of a large flat object (a catalogue or a box lying past the
    table's visible edge, mOSD dev test60: 6 cm) is not a table."""
    support_min_share: float = 0.1
    """A support candidate holds at least 10% of the sampled points: smaller planes are box faces."""
    support_fallback_share: float = 0.03
    """When none of the ``support_candidates`` planes can be a support and the dominant one is a wall
    seen from above (its normal towards the image's bottom), smaller planes, down to 3% of the sampled
    points, are tried before the dominant plane is taken (a shelf bin's floor seen through its opening,
    the shelf's front face filling the rest of the frame: 5% in the tests' shelf frames)."""
    depth_jump: float = 0.012
    """Neighbouring pixels whose depths differ by more than 1.2% of the depth lie on different surfaces:
    a continuous surface steps z*tan(a)/f per pixel, which reaches 1.2% of z only beyond a = 81 degrees."""
    depth_smoothing_px: int = 5
    """Box filter (pixels) on inverse depth before the crease test: averages the Kinect's 1/8-pixel
    disparity steps (constant in inverse depth) over 25 pixels."""
    crease_offset_px: int = 7
    """Half-length (pixels) of the three-point crease probe, ~1 cm at 0.8 m: longer than the depth
    smoothing (so the crease survives it), shorter than the smallest object face."""
    crease_angle: float = 40.0
    """A pixel where the surface bends concavely by more than 40 degrees (seen from the camera) is a crease:
    stacked and touching objects meet at ~90 degrees, the insides of bowls bend a few degrees per cm."""
    base_height: float = 0.004
    """Pixels between 4 mm and ``height_min`` above the table join the object next to them (its base):
    the table's own points lie within ~3 mm of the refitted plane at these distances."""
    base_reach_px: int = 3
    """... if within 3 pixels of the object (the base is a band under its lowest found pixels)."""
    piece_min_area: float = 0.0005
    """Pieces smaller than 5 cm^2 before re-joining are crease debris; they join a neighbour or vanish."""
    object_min_area: float = 0.0025
    """An object covers at least 25 cm^2 of visible surface (PCL's 100 voxels of 5 mm) after re-joining."""
    join_distance: float = 0.02
    """Pieces within 2 cm (the Euclidean clustering tolerance) whose tops are level are one object
    (a mug and its handle); a stacked or leaning object has a different top."""
    float_height: float = 0.03
    """A piece whose lowest point is 3 cm above the table stands on nothing: it hangs on another piece."""
    attach_distance: float = 0.04
    """A floating piece joins a piece within 4 cm whose height range holds it (the loop handle of a
    bottle leaves up to ~3 cm of hidden or missing depth between it and the body)."""
    handle_max_area: float = 0.0015
    """A floating piece joins a body only if it covers at most 15 cm^2 (a mug's handle seen from the side,
    the visible part of a bottle's loop handle): an object stacked on others floats too, but is bigger.
    Learn scores the same from 8 to 30 cm^2; 15 was chosen on dev (small stacked boxes), see bench."""
    join_top_tolerance: float = 0.01
    """Tops within 1 cm (the RANSAC tolerance) count as level when re-joining pieces; also the margin
    by which the inside of a container may reach past its outer wall's circle."""
    colour_similarity: float = 0.3
    """Two level-topped pieces re-join (across a gap, an occluder or a 2 cm seam) only if their colour
    histograms intersect by at least this much: the two sides of one occluded box share their colours,
    two touching boxes of the same height usually do not. Learn alone picks 0.2; 0.3 was chosen on learn
    + dev (bench_segment's grid and leave-one-group-out table)."""
    colour_split_distance: float = 70.0
    """A piece splits in two by colour only if the two mean colours are more than 70 apart in OpenCV's
    8-bit CIELAB (L* x 2.55, a*, b*; a red against a blue box is ~135, two shades of cardboard ~20);
    0 switches the split off."""
    colour_split_cover: float = 0.95
    """... and the two largest single-coloured regions hold 95% of the piece (a printed box breaks into
    many small regions instead)."""
    colour_split_outline: float = 0.25
    """... and each of the two regions runs along the piece's outer outline for at least a quarter of
    its own boundary: two boxes side by side each do (0.6-0.75 measured), a print band or label inside
    one face does not (0-0.13). Set from rendered synthetic scenes (a book's title band was split off
    and named a second book); it changes no split on mosd/learn and one on dev (F1 unchanged)."""
    colour_split_sample: int = 500
    """The 2-means runs on every k-th pixel of a piece, 500 to 1000 of them (then every pixel goes to its
    nearer centre): learn F1 is the same (0.987) at 250, 500, 1000 and 2000 (the previous default), and
    500 makes the k-means ~3x cheaper than 2000; see bench_segment's k-means table."""
    colour_split_attempts: int = 2
    """Two k-means runs from k-means++ seeds (OpenCV), the more compact kept: one scores the same on learn
    but 0.004-0.008 lower on the rendered synthetic scenes (bench_segment's k-means table)."""
    join_gap_px: int = 10
    """Pieces closer than 10 pixels in the image count as adjacent (a rim or crease between them)."""
    occluder_margin: float = 0.02
    """Pixels between two pieces occlude them when at least 2 cm nearer to the camera."""
    occluded_fraction: float = 0.8
    """Two level-topped pieces are one occluded object when 80% of the image gap between them is an
    occluder (or no depth): the object continues behind it."""
    nested_fraction: float = 0.9
    """A piece with 90% of its footprint inside another object's footprint hull, and not higher, is part
    of it (a bowl's bottom)."""
    container_max_radius: float = 0.2
    """An outer wall whose footprint is a circle arc (curving away from the camera) up to 20 cm in radius
    holds the piece seen behind it within the circle (the inside of its bowl, pot or mug)."""
    container_fit_tolerance: float = 0.1
    """... when the footprint fits the circle to within 10% of its radius (median residual)."""
