"""Method "auto" (organised region growing + re-joining): object F1 on real mOSD scenes, exact synthetic
cases (stacked, occluded, side by side) and the building blocks."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from segment_scoring import gt_ids, match_objects
from segment_synthetic import kinect_noise, render, render_level_camera, table_lift, warp_table

from kinrec.segment import SegmentConfig, segment
from kinrec.segment.region import (
    circle_fit,
    concave_creases,
    fill_from_nearest,
    grid_components,
)

# Two or three scenes of each group: boxes 0-16, stacked 17-24, occluded 25-32, cylindric 33-44.
SCENES = [2, 13, 18, 21, 24, 27, 28, 31, 33, 36, 38, 41]


def test_auto_f1_on_mosd_scenes(load_scene, mosd_gt):
    tp = n_pred = n_gt = 0
    for i in SCENES:
        frame, labels = load_scene(i)
        seg = segment(frame, "auto")
        assert seg.method == "auto"
        objects = mosd_gt[f"learn{i}"]["objects"]
        t, p = match_objects(seg.label_image(frame.shape).ravel(), gt_ids(labels, objects), len(objects),
                             labels != 0)
        tp, n_pred, n_gt = tp + t, n_pred + p, n_gt + len(objects)
    f1 = 2 * tp / (n_pred + n_gt)
    # PCL's best (supervoxels + LCCP) scores 0.895 over all 45 scenes, the dominant plane 0.83.
    assert f1 >= 0.93, f"auto F1 {f1:.3f} ({tp} of {n_gt} objects, {n_pred} predicted)"


def test_auto_table_matches_pcl(load_scene, reference_dir):
    import json

    ref = json.loads((reference_dir / "mosd_segment" / "learn33.json").read_text())
    frame, _ = load_scene(33)
    plane = segment(frame, "auto").tables[0].coefficients
    assert math.degrees(math.acos(min(1.0, plane[:3] @ np.asarray(ref["plane"][:3])))) < 1.0
    assert abs(plane[3] - ref["plane"][3]) < 0.005


def _iou_matches(seg, truth: np.ndarray, n_truth: int) -> int:
    pred = seg.label_image(seg.objects[0].mask.shape).ravel() if seg.objects else np.zeros_like(truth)
    return match_objects(pred, truth, n_truth, np.ones(len(truth), dtype=bool))[0]


STACKED = [((-0.1, -0.1, 0), (0.1, 0.1, 0.08)), ((-0.05, -0.05, 0.08), (0.05, 0.05, 0.18))]
OCCLUDED = [((-0.2, 0.05, 0), (0.2, 0.12, 0.12)), ((-0.04, -0.1, 0), (0.04, -0.04, 0.3))]
APART = [((-0.15, -0.05, 0), (-0.05, 0.05, 0.1)), ((0.05, -0.05, 0), (0.15, 0.06, 0.15))]


@pytest.mark.parametrize("size", [(320, 240), (640, 480)])
def test_stacked_boxes_are_cut_at_the_concave_crease(size):
    frame, label = render(STACKED, width=size[0], height=size[1])
    seg = segment(frame, "auto")
    assert len(seg.objects) == 2
    assert _iou_matches(seg, np.where(label >= 2, label - 1, 0), 2) == 2
    assert len(segment(frame, "plane").objects) == 1  # Euclidean clustering merges them


@pytest.mark.parametrize("size", [(320, 240), (640, 480)])
def test_occluded_box_is_rejoined(size):
    frame, label = render(OCCLUDED, width=size[0], height=size[1])
    seg = segment(frame, "auto")
    assert len(seg.objects) == 2
    assert _iou_matches(seg, np.where(label >= 2, label - 1, 0), 2) == 2
    assert len(segment(frame, "plane").objects) == 3  # the box behind falls apart


@pytest.mark.parametrize("seed", [0, 1])
def test_kinect_depth_noise_changes_nothing(seed):
    for boxes in (STACKED, OCCLUDED, APART):
        frame, label = render(boxes, width=640, height=480)
        seg = segment(kinect_noise(frame, seed), "auto")
        assert len(seg.objects) == 2
        assert _iou_matches(seg, np.where(label >= 2, label - 1, 0), 2) == 2


def test_apart_boxes_and_sizes():
    frame, label = render(APART, width=320, height=240)
    seg = segment(frame, "auto")
    assert [o.index for o in seg.objects] == [0, 1]
    assert _iou_matches(seg, np.where(label >= 2, label - 1, 0), 2) == 2
    assert seg.objects[0].size[2] == pytest.approx(0.15, abs=0.005)
    assert seg.objects[1].size[2] == pytest.approx(0.10, abs=0.005)
    assert set(seg.ms) >= {"plane", "grow", "rejoin", "total"}


def test_segment_is_deterministic():
    frame, _ = render(OCCLUDED, width=320, height=240)
    a, b = segment(frame), segment(frame)
    np.testing.assert_array_equal(a.label_image(frame.shape), b.label_image(frame.shape))
    np.testing.assert_array_equal(a.tables[0].coefficients, b.tables[0].coefficients)


def test_unorganised_frame_with_pixels_is_put_back_on_its_grid():
    frame, _ = render(APART, width=320, height=240)
    seg = segment(frame.dropna(), "auto")  # dropna keeps each point's (u, v)
    assert seg.method == "auto" and seg.path == "projected" and seg.projection.source == "pixels"
    assert len(seg.objects) == 2
    assert seg.objects[0].mask is None and seg.objects[0].bbox is None  # masks are of organised frames


def test_frame_labels_are_not_used():
    frame, label = render(APART, width=320, height=240)
    a = segment(frame).label_image(frame.shape)
    frame.labels = np.arange(len(frame), dtype=np.int32)  # garbage ground truth
    np.testing.assert_array_equal(segment(frame).label_image(frame.shape), a)


def _v_profile(k: float, z0: float = 0.8, fx: float = 525.0, width: int = 81) -> np.ndarray:
    """(9, width) float32 inverse depth of a V-shaped surface seen along its axis: arms at slope k to the
    image plane (bend angle 2 atan k), centre at z0; k > 0 a concave valley (centre farthest), k < 0 a
    convex ridge. A ray u/f meets z = z0 - k |x| (x = z u / f) at z = z0 / (1 + k |u| / f)."""
    u = np.abs(np.arange(width, dtype=np.float64) - width // 2)
    z = z0 / (1 + k * u / fx)
    return np.tile(1 / z, (9, 1)).astype(np.float32)


@pytest.mark.parametrize(("k", "expect"), [(1.0, True), (0.5, True), (0.18, False), (0.0, False),
                                           (-1.0, False), (-0.18, False)])
def test_creases_only_at_sharp_concave_bends(k, expect):
    cfg = SegmentConfig()  # 40 degrees: a bend of 2 atan(0.5) = 53 is a crease, 2 atan(0.18) = 20 is not
    inv = _v_profile(k)
    ok = np.ones(inv.shape, dtype=bool)
    crease = concave_creases(inv, ok, cfg.crease_offset_px, cfg.crease_angle, 525.0)
    assert crease[4, 40] == expect
    assert not crease[4, :25].any()  # flat arms are never creases


def test_creases_ignore_planes_at_any_slant():
    u, v = np.meshgrid(np.arange(60) - 30.0, np.arange(40) - 20.0)
    for normal in ([0, 0, -1], [0.5, -0.3, -0.8], [0, -0.8, -0.6]):
        n = np.asarray(normal) / np.linalg.norm(normal)
        # plane n·p + 0.7 = 0 along the ray (u/f, v/f, 1) z: z = -0.7 / (n·ray)
        inv = -(n[0] * u / 525 + n[1] * v / 525 + n[2]) / 0.7
        assert not concave_creases(inv.astype(np.float32), np.ones(u.shape, dtype=bool), 7, 40.0, 525.0).any()


def test_grid_components_cut_at_depth_jumps():
    z = np.full((20, 30), 0.8, dtype=np.float32)
    z[:, 15:] = 0.85  # a 5 cm step: more than 1.2% of the depth
    z[:, 5] = 0.805  # a 5 mm step: a continuous surface
    count, labels = grid_components(np.ones(z.shape, dtype=bool), z, 0.012)
    assert count == 2
    assert (labels[:, :15] == labels[0, 0]).all() and (labels[:, 15:] == labels[0, 20]).all()



def _components_by_sparse_graph(nodes, z, jump):
    """The plain definition: scipy's connected components of the 4-neighbour graph, edges where the
    depths are continuous; numbered by first node in raster order, as scipy numbers them."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    h, w = nodes.shape
    idx = np.full((h, w), -1, dtype=np.int64)
    idx[nodes] = np.arange(int(nodes.sum()))
    heads, tails = [], []
    for dv, du in ((0, 1), (1, 0)):
        a, b = idx[:h - dv, :w - du], idx[dv:, du:]
        za, zb = z[:h - dv, :w - du], z[dv:, du:]
        with np.errstate(invalid="ignore"):
            ok = (a >= 0) & (b >= 0) & (np.abs(za - zb) <= jump * za)
        heads.append(a[ok])
        tails.append(b[ok])
    n = int(nodes.sum())
    graph = coo_matrix((np.ones(sum(map(len, heads)), dtype=np.int8),
                        (np.concatenate(heads), np.concatenate(tails))), shape=(n, n))
    count, lab = connected_components(graph, directed=False)
    labels = np.full((h, w), -1, dtype=np.int64)
    labels[nodes] = lab
    return count, labels


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(1, 40), st.integers(1, 40), st.floats(0.3, 0.95))
def test_grid_components_equal_the_sparse_graph_definition(seed, h, w, density):
    """The OpenCV labelling of the edge-doubled grid gives the graph's components, numbered alike."""
    rng = np.random.default_rng(seed)
    z = (0.8 + 0.05 * rng.random((h, w))).astype(np.float32)
    z[rng.random((h, w)) < 0.05] = np.nan
    nodes = rng.random((h, w)) < density
    count, labels = grid_components(nodes, z, 0.03)
    ref_count, ref_labels = _components_by_sparse_graph(nodes, z, 0.03)
    assert count == ref_count
    np.testing.assert_array_equal(labels, ref_labels)


def test_fill_from_nearest():
    lab = np.zeros((5, 9), dtype=np.int32)
    lab[:, :3] = 1
    lab[:, 6:] = 2
    where = np.ones_like(lab, dtype=bool)
    where[0, 4] = False
    out = fill_from_nearest(lab, where, 2.0)
    assert (out[:, 3] == 1).all() and (out[:, 5] == 2).all()
    assert out[0, 4] == 0 and out[1, 4] in (1, 2)
    assert (fill_from_nearest(lab, where, 0.5) == lab).all()


@settings(max_examples=30, deadline=None)
@given(cx=st.floats(-1, 1), cy=st.floats(-1, 1), r=st.floats(0.02, 0.5), start=st.floats(0, 6),
       span=st.floats(0.5, 3))
def test_circle_fit_recovers_arcs(cx, cy, r, start, span):
    t = np.linspace(start, start + span, 50)
    uv = np.stack([cx + r * np.cos(t), cy + r * np.sin(t)], axis=1)
    centre, radius, resid = circle_fit(uv)
    np.testing.assert_allclose(centre, [cx, cy], atol=1e-6 + 1e-6 / span**2)
    assert radius == pytest.approx(r, rel=1e-5) and resid < 1e-6


def test_floating_handle_joins_its_body():
    body = ((-0.05, -0.05, 0), (0.05, 0.05, 0.2))
    handle = ((0.08, -0.05, 0.08), (0.095, -0.03, 0.16))  # 3 cm beside the body, standing on nothing
    frame, label = render([body, handle], width=640, height=480)
    seg = segment(frame, "auto")
    assert len(seg.objects) == 1
    assert _iou_matches(seg, np.where(label >= 2, 1, 0), 1) == 1
    on_handle = seg.label_image(frame.shape).ravel()[label == 3]
    assert np.count_nonzero(on_handle == 1) > 0.8 * len(on_handle)
    # Above the body's top it is not a handle (something held over it): two objects.
    frame, _ = render([body, ((0.08, -0.05, 0.18), (0.13, -0.03, 0.28))], width=640, height=480)
    assert len(segment(frame, "auto").objects) == 2


TOUCHING = [((-0.1, -0.05, 0), (0.0, 0.05, 0.10)), ((0.0, -0.05, 0), (0.1, 0.05, 0.10))]


@pytest.mark.parametrize("noisy", [False, True])
def test_touching_boxes_of_different_colours_split(noisy):
    """Two boxes of one height side by side: no depth jump, no crease, only the colour changes."""
    frame, label = render(TOUCHING, width=640, height=480, colors=[(200, 30, 30), (30, 30, 200)])
    if noisy:
        frame = kinect_noise(frame)
    seg = segment(frame, "auto")
    assert len(seg.objects) == 2
    assert _iou_matches(seg, np.where(label >= 2, label - 1, 0), 2) == 2
    # Of one colour they are one object as far as anything can tell.
    frame, _ = render(TOUCHING, width=640, height=480, colors=[(200, 30, 30), (200, 30, 30)])
    assert len(segment(frame, "auto").objects) == 1


def test_warped_table_joins_no_objects():
    """The far end of the table rises 3 cm (a warped top / depth distortion), past height_min."""
    far_boxes = [((-0.25, 0.2, 0), (-0.05, 0.3, 0.06)), ((0.05, 0.2, 0), (0.25, 0.3, 0.06))]
    frame, label = render(far_boxes, width=640, height=480)
    seg = segment(warp_table(frame, label, 0.03), "auto")
    pred = seg.point_labels(len(label))
    assert len(seg.objects) == 2
    assert not ((pred > 0) & (label == 1)).any()  # no table point in any object
    assert _iou_matches(seg, np.where(label >= 2, label - 1, 0), 2) == 2


def test_a_table_bent_up_far_away_stays_table():
    """The far half of the table rises 2 cm (a warped top; Kinect noise on every pixel), the two boxes
    standing there rise with it: the table's quadric refit (``table_warp``) keeps all of it table, so
    there are two objects with no table pixel in either. With the plane only, the risen strip of table
    comes out as an object of its own (the issue's 80 x 32 cm "object")."""
    rise, bend = 0.02, 0.0
    lift = float(table_lift(0.3, rise, bend))
    boxes = [((-0.25, 0.25, lift), (-0.05, 0.35, lift + 0.06)), ((0.05, 0.25, lift), (0.25, 0.35, lift + 0.06))]
    frame, label = render(boxes, width=640, height=480)
    frame = kinect_noise(warp_table(frame, label, rise, bend))
    seg = segment(frame, "auto")
    pred = seg.point_labels(len(label))
    assert len(seg.objects) == 2
    assert not ((pred > 0) & (label == 1)).any()
    assert _iou_matches(seg, np.where(label >= 2, label - 1, 0), 2) == 2
    flat = segment(frame, "auto", SegmentConfig(table_warp_rounds=0)).point_labels(len(label))
    assert np.count_nonzero((flat > 0) & (label == 1)) > 1000


def test_table_warp_recovers_a_bent_top_and_leaves_a_flat_one():
    """A top bent up 3 cm towards its far edge (1 mm noise) is brought back to within the noise by the
    quadric, which its plane alone leaves 1 cm and more off; a flat top keeps its plane (None)."""
    from kinrec.segment.geometry import fit_plane
    from kinrec.segment.region import _unwarped_height, table_warp

    rng = np.random.default_rng(3)
    u, v = rng.uniform(-0.5, 0.5, 4000), rng.uniform(-0.4, 0.4, 4000)
    for rise in (0.0, 0.03):
        lift = rise * ((v + 0.4) / 0.8) ** 2
        # A level camera 0.7 m above the table: camera y grows downwards, so a lifted point has less y.
        points = np.stack([u, 0.7 - lift + rng.normal(0, 0.001, len(u)), 0.9 + v], axis=1)
        plane = fit_plane(points[lift < 0.005])
        inliers = np.abs(points @ plane[:3] + plane[3]) <= 0.01
        warp = table_warp(points, plane, inliers, SegmentConfig())
        assert (warp is not None) == (rise > 0)
        if warp is not None:
            height = (points @ plane[:3] + plane[3]).astype(np.float32)
            assert np.abs(height).max() > 0.01
            flat = _unwarped_height(points.astype(np.float32), height, plane, warp, np.ones(len(u), bool))
            assert np.abs(flat).max() < 0.005  # every point back on the table, within the noise


def test_repeated_runs_give_the_same_points(load_scene):
    """Point for point on a real scene (RANSAC, k-means and every other random step are seeded)."""
    frame, _ = load_scene(28)
    runs = [segment(frame, "auto") for _ in range(3)]
    for other in runs[1:]:
        assert len(other.objects) == len(runs[0].objects)
        for a, b in zip(runs[0].objects, other.objects):
            np.testing.assert_array_equal(a.indices, b.indices)
        np.testing.assert_array_equal(other.tables[0].coefficients, runs[0].tables[0].coefficients)


def test_a_wall_is_never_the_table():
    """A level camera sees mostly wall (the dominant plane) and a strip of table with a box on it."""
    frame, label = render_level_camera(((-0.05, 0.2, 0.85), (0.05, 0.3, 0.95)))
    assert np.count_nonzero(label == 3) > 2 * np.count_nonzero(label == 1)
    seg = segment(frame, "auto")
    assert seg.tables[0].normal @ np.array([0.0, -1.0, 0.0]) > 0.99  # the table top, facing up
    assert len(seg.tables) == 1  # nor a further support
    assert len(seg.objects) == 1
    assert _iou_matches(seg, np.where(label == 2, 1, 0), 1) == 1


def test_object_past_the_visible_table_edge_is_kept_but_not_things_behind_the_table():
    """With an 8 cm hull margin, a box hiding the table's far edge and 6 cm past the visible table is kept
    whole (the table goes on under it); a box standing 25 cm behind the table (a chair, a person) is not."""
    edge = ((-0.05, 0.44, 0), (0.05, 0.56, 0.1))
    behind = ((0.2, 0.75, 0), (0.3, 0.85, 0.2))
    frame, label = render([edge, behind], width=640, height=480)
    assert np.count_nonzero(label == 3) > 1000  # the box behind is in view
    seg = segment(frame, "auto", SegmentConfig(hull_margin=0.08))
    assert len(seg.objects) == 1
    assert _iou_matches(seg, np.where(label == 2, 1, 0), 1) == 1
    pred = seg.point_labels(len(label))
    assert np.count_nonzero(pred[label == 2]) > 0.95 * np.count_nonzero(label == 2)
    # PCL's prism (no margin, the default) cuts the box at the visible table's edge.
    cut = segment(frame, "auto").point_labels(len(label))
    assert np.count_nonzero(cut[label == 2]) < 0.95 * np.count_nonzero(label == 2)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(1, 5000), count=st.integers(1, 40_000),
       wanted=st.integers(1, 20))
def test_members_are_the_ascending_pixels_of_each_label(seed, n, count, wanted):
    from kinrec.segment.region import _members

    rng = np.random.default_rng(seed)
    flat = rng.integers(-1, min(count, 60) + 1, n)
    labels = rng.choice(np.arange(min(count, 60) + 1), min(wanted, min(count, 60) + 1), replace=False)
    got = _members(flat, labels, count)
    assert all(np.array_equal(g, np.flatnonzero(flat == lab)) for g, lab in zip(got, labels))
    # Given every pixel of a label that is not -1 as candidates (the fill stage's labelled pixels).
    got = _members(flat, labels, count, np.flatnonzero(flat >= 0))
    assert all(np.array_equal(g, np.flatnonzero(flat == lab)) for g, lab in zip(got, labels) if lab >= 0)


def _occluded_gap_by_linspace(a, b, z, fg, owner, pair, z_near, margin):
    """The occluded-gap fraction as first written (np.linspace, np.mean): the reference for the test below."""
    n = int(max(abs(a[0] - b[0]), abs(a[1] - b[1])))
    if n < 2:
        return 0.0
    t = np.linspace(0, 1, n + 1)
    us = np.rint(a[0] + t * (b[0] - a[0])).astype(int)
    vs = np.rint(a[1] + t * (b[1] - a[1])).astype(int)
    own, zz, f = owner[vs, us], z[vs, us], fg[vs, us]
    with np.errstate(invalid="ignore"):
        nearer = f & (zz < z_near - margin)
    hidden = ~np.isfinite(zz) | nearer
    counted = (own != pair[0]) & (own != pair[1]) & ~(f & (own < 0) & ~nearer)
    if counted.sum() < 2:
        return 0.0
    return float(hidden[counted].mean())


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 10_000), w=st.integers(4, 90), h=st.integers(4, 90))
def test_occluded_gap_is_the_linspace_and_mean_fraction(seed, w, h):
    from kinrec.segment.region import _occluded_gap

    rng = np.random.default_rng(seed)
    z = rng.uniform(0.6, 1.0, size=(h, w)).astype(np.float32)
    z[rng.random((h, w)) < 0.1] = np.nan
    fg = rng.random((h, w)) < 0.7
    owner = rng.integers(-1, 4, size=(h, w))
    cfg = SegmentConfig()
    for _ in range(10):
        a = rng.uniform(0, [w - 1, h - 1])
        b = rng.integers(0, [w, h]).astype(np.float64)
        z_near = float(rng.uniform(0.6, 1.0))
        want = _occluded_gap_by_linspace(a, b, z, fg, owner, (0, 1), z_near, cfg.occluder_margin)
        assert _occluded_gap(a, b, z, fg, owner, (0, 1), z_near, cfg) == want


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000), na=st.integers(1, 400), nb=st.integers(1, 400), shift=st.integers(0, 60))
def test_closest_boundary_pixels_is_the_full_query(seed, na, nb, shift):
    from types import SimpleNamespace

    from scipy.spatial import cKDTree

    from kinrec.segment.region import _closest_boundary_pixels

    rng = np.random.default_rng(seed)

    def piece(n, off):
        bpx = rng.integers(0, 40, size=(n, 2)).astype(np.float64) + off
        return SimpleNamespace(bpx=bpx, bpx_lo=bpx.min(axis=0), bpx_hi=bpx.max(axis=0), tree_px=cKDTree(bpx))

    a, b = piece(na, 0), piece(nb, shift)
    dist, near = a.tree_px.query(b.bpx, k=1)
    k = int(np.argmin(dist))
    assert _closest_boundary_pixels(a, b) == (int(near[k]), k, float(dist[k]))


@settings(max_examples=80, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(1, 3000), ties=st.booleans(), f32=st.booleans(),
       q=st.sampled_from([(2, 98), (50,), (0, 100), (10, 37.5, 90)]))
def test_percentiles_are_numpys(seed, n, ties, f32, q):
    from kinrec.segment.region import percentiles

    rng = np.random.default_rng(seed)
    values = rng.integers(0, 7, n) * 0.003 if ties else rng.normal(size=n) * 0.05
    values = values.astype(np.float32 if f32 else np.float64)
    expected = np.percentile(values, q)
    got = percentiles(values, q)
    assert got.dtype == expected.dtype and np.array_equal(got, expected)


def test_a_print_inside_one_face_is_not_split_off():
    """A dark band printed inside a box's top (a book's title) is two colours without a depth cue,
    like two boxes side by side, but it does not reach the outline: one object. Without the outline
    rule the same frame splits, so the test exercises the rule."""
    from dataclasses import replace

    from kinrec.segment.region import outline_share

    frame, label = render([((-0.12, -0.08, 0), (0.12, 0.08, 0.05))], width=640, height=480,
                          colors=[(230, 220, 190)])
    img = label.reshape(frame.shape) == 2
    rows, cols = np.flatnonzero(img.any(axis=1)), np.flatnonzero(img.any(axis=0))
    r0, r1, c0, c1 = rows[0], rows[-1], cols[0], cols[-1]
    band = np.zeros_like(img)
    band[r0 + (r1 - r0) // 4: r1 - (r1 - r0) // 4, c0 + (c1 - c0) // 4: c1 - (c1 - c0) // 4] = True
    band &= img
    colours = frame.colors.reshape(*frame.shape, 3).copy()
    colours[band] = (40, 30, 120)
    frame = replace(frame, colors=colours.reshape(-1, 3))
    assert outline_share(img, band) == 0.0 and outline_share(img, img & ~band) > 0.5
    assert len(segment(frame, "auto").objects) == 1
    assert len(segment(frame, "auto", config=SegmentConfig(colour_split_outline=0.0)).objects) == 2


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(1, 3000), scale=st.sampled_from([1.0, 255.0, 1e4]))
def test_square_distance_is_the_row_sum_of_squares(seed, n, scale):
    from kinrec.segment.region import _square_distance

    rng = np.random.default_rng(seed)
    points = (rng.random((n, 3)) * scale).astype(np.float32)
    centre = (rng.random(3) * scale).astype(np.float32)
    expected = ((points - centre) ** 2).sum(axis=1)
    got = _square_distance(points, centre)
    assert got.dtype == expected.dtype and np.array_equal(got, expected)


@pytest.mark.parametrize("scene", [20, 28, 38])
def test_the_pair_prefilter_of_rejoin_leaves_out_no_join(load_scene, monkeypatch, scene):
    """``rejoin`` tests only the pairs ``_candidate_pairs`` lets through: with every pair tested instead,
    the objects are the same (real scenes, and a few settings that make more pairs join)."""
    from dataclasses import replace

    import kinrec.segment.region as region

    frame, _ = load_scene(scene)
    configs = [SegmentConfig(), replace(SegmentConfig(), colour_similarity=0.0, handle_max_area=0.003),
               replace(SegmentConfig(), join_top_tolerance=0.03, occluded_fraction=0.5)]
    fast = [segment(frame, "auto", cfg).label_image(frame.shape) for cfg in configs]

    def every_pair(pieces, config):
        has = [len(p.bpx) > 0 for p in pieces]
        return [(i, j) for i in range(len(pieces)) for j in range(i + 1, len(pieces)) if has[i] and has[j]]

    monkeypatch.setattr(region, "_candidate_pairs", every_pair)
    for cfg, labels in zip(configs, fast):
        np.testing.assert_array_equal(segment(frame, "auto", cfg).label_image(frame.shape), labels)


def test_two_tables_at_different_heights_each_hold_their_box():
    """A low table and a 20 cm higher one beside it, a box on each: two tables, both boxes found, each
    on its own table (its base on that table's plane)."""
    tables = [((-0.55, -0.35), (-0.03, 0.35), 0.0), ((0.03, -0.35), (0.55, 0.35), 0.2)]
    boxes = [((-0.35, -0.05, 0.0), (-0.22, 0.06, 0.12)), ((0.2, -0.05, 0.2), (0.32, 0.05, 0.28))]
    frame, label = render(boxes, width=640, height=480, tables=tables)
    seg = segment(frame, "auto")
    assert len(seg.tables) == 2
    assert len(seg.objects) == 2
    assert _iou_matches(seg, np.where(label >= 2, label - 1, 0), 2) == 2
    pred = seg.point_labels(len(label))
    assert not ((pred > 0) & (label == 1)).any()  # no table point in an object
    for obj in seg.objects:
        plane = seg.tables[obj.table].coefficients
        base = obj.points[:, :3].astype(np.float64) @ plane[:3] + plane[3]
        assert base.min() == pytest.approx(0.0, abs=0.01)  # the box stands on the table it is assigned to
    assert {obj.table for obj in seg.objects} == {0, 1}
    # With one support only (max_tables 1) the box on the other table is lost.
    assert len(segment(frame, "auto", SegmentConfig(max_tables=1)).objects) == 1


def test_further_supports_finds_a_table_beside_but_not_a_floor_under_or_a_wall():
    """Sampled points of a level camera's view (camera y down): the first table 0.7 m below the camera, a
    second one 20 cm higher beside it, the floor 1.4 m below (under and around the first table) and a
    wall 2 m ahead, down to the floor. Only the second table is a further support: the floor is farther
    than ``support_max_step`` below, the wall is not parallel (its points at the tables' heights are no
    patch of them), and a board over the first table (a shelf above it) overlaps its hull."""
    from kinrec.segment.geometry import fit_plane
    from kinrec.segment.region import further_supports

    rng = np.random.default_rng(5)

    def patch(n, x, y, z):
        return np.stack([rng.uniform(*x, n), rng.uniform(*y, n), rng.uniform(*z, n)], axis=1)

    first = patch(1500, (-0.6, -0.05), (0.7, 0.7), (0.8, 1.4))
    second = patch(900, (0.05, 0.6), (0.5, 0.5), (0.8, 1.4))
    floor = patch(900, (-1.0, 1.0), (1.4, 1.4), (1.5, 2.0))
    floor = np.concatenate([floor, patch(300, (-1.0, 1.0), (1.4, 1.4), (0.8, 1.5))])
    wall = patch(900, (-1.0, 1.0), (-0.5, 1.4), (2.0, 2.0))
    points = np.concatenate([first, second, floor, wall])
    points += rng.normal(0, 0.001, points.shape)
    plane = fit_plane(points[:1500])
    inliers = np.abs(points @ plane[:3] + plane[3]) <= 0.01
    found = further_supports(points, plane, inliers, SegmentConfig())
    assert len(found) == 1
    other, other_inliers = found[0]
    assert abs(other[:3] @ plane[:3]) > 0.999 and other[3] == pytest.approx(0.5, abs=0.005)
    assert other_inliers[1500:2400].mean() > 0.95 and not other_inliers[:1500].any()
    assert further_supports(points, plane, inliers, SegmentConfig(max_tables=1)) == []
    board = patch(900, (-0.6, -0.05), (0.45, 0.45), (0.8, 1.4))  # over the first table, instead of the second
    points = np.concatenate([first, board, floor, wall]) + rng.normal(0, 0.001, (4500, 3))
    inliers = np.abs(points @ plane[:3] + plane[3]) <= 0.01
    assert further_supports(points, plane, inliers, SegmentConfig()) == []
