"""Separating-axis overlap and gap against shapely; headings from displacement."""

import numpy as np
import shapely
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from planner.geometry import (
    _longer_than,
    box_corners_m,
    box_tracks,
    path_headings_rad,
    sat_overlap_gap,
    sat_separation_m,
    sat_separation_near_m,
)

coord = st.floats(-8.0, 8.0)
angle = st.floats(-np.pi, np.pi)
size = st.floats(0.3, 12.0)


def polygon(x, y, h, length, width):
    return shapely.Polygon(box_corners_m([x, y], h, length, width))


@given(coord, coord, angle, size, size, coord, coord, angle, size, size, st.sampled_from([0.8, 1.0, 1.2]))
@settings(max_examples=150, deadline=None)
def test_sat_matches_shapely_overlap_and_bounds_distance(x1, y1, h1, l1, w1, x2, y2, h2, l2, w2, scale):
    a = box_tracks([[[x1, y1]]], [[h1]], l1, w1, dtype=np.float64)
    b = box_tracks([[[x2, y2]]], [[h2]], l2, w2, dtype=np.float64)
    overlap, gap = sat_overlap_gap(a, b, scale)
    pa = polygon(x1, y1, h1, l1 * scale, w1 * scale)
    pb = polygon(x2, y2, h2, l2 * scale, w2 * scale)
    distance = shapely.distance(pa, pb)
    # Exactly touching boxes are a measure-zero case that float rounding may put either way.
    assume(distance > 1e-9 or shapely.intersection(pa, pb).area > 1e-9)
    assert bool(overlap[0, 0, 0]) == pa.intersects(pb)
    assert gap[0, 0, 0] >= 0.0
    assert gap[0, 0, 0] <= distance + 1e-9
    if overlap[0, 0, 0]:
        assert gap[0, 0, 0] == 0.0


def test_float32_blocked_kernel_agrees_with_shapely_on_random_boxes():
    rng = np.random.default_rng(7)
    n_a, n_b, steps = 7, 11, 5
    ca, cb = rng.uniform(-10, 10, (n_a, steps, 2)), rng.uniform(-10, 10, (n_b, steps, 2))
    ha, hb = rng.uniform(-np.pi, np.pi, (n_a, steps)), rng.uniform(-np.pi, np.pi, (n_b, steps))
    la, lb = rng.uniform(0.5, 6, n_a), rng.uniform(0.5, 12, n_b)
    wa, wb = rng.uniform(0.5, 3, n_a), rng.uniform(0.5, 3, n_b)
    a, b = box_tracks(ca, ha, la, wa), box_tracks(cb, hb, lb, wb)
    scales = (0.8, 1.2)
    for chunk in (1, 3, 50):
        sep = sat_separation_m(a, b, scales, chunk_rows=chunk)
        for k, s in enumerate(scales):
            pa = shapely.polygons(box_corners_m(ca, ha, s * la[:, None], s * wa[:, None]))
            pb = shapely.polygons(box_corners_m(cb, hb, s * lb[:, None], s * wb[:, None]))
            dist = shapely.distance(pa[:, None, :], pb[None, :, :])
            hits = shapely.intersects(pa[:, None, :], pb[None, :, :])
            clear = np.abs(dist) > 1e-3
            np.testing.assert_array_equal((sep[k] <= 0)[clear | ~hits], hits[clear | ~hits])
            assert np.all(np.maximum(sep[k], 0) <= dist + 1e-4)


def test_gap_equals_distance_for_axis_aligned_boxes_side_by_side():
    a = box_tracks([[[0.0, 0.0]]], [[0.0]], 4.0, 2.0)
    b = box_tracks([[[0.0, 5.0]]], [[0.0]], 4.0, 2.0)
    overlap, gap = sat_overlap_gap(a, b)
    assert not overlap[0, 0, 0]
    np.testing.assert_allclose(gap[0, 0, 0], 3.0, rtol=1e-6)


def test_headings_follow_displacement_and_keep_last_heading_when_stopped():
    xy = np.array([[[1.0, 0.0], [1.0, 1.0], [1.0, 1.0 + 1e-4], [1.0, 1.0 + 2e-4]]])
    heading = path_headings_rad(xy, start_xy_m=[[0.0, 0.0]], start_heading_rad=[2.0])
    np.testing.assert_allclose(heading[0], [0.0, np.pi / 2, np.pi / 2, np.pi / 2])


def test_stationary_path_keeps_the_observed_heading():
    xy = np.zeros((1, 3, 2))
    heading = path_headings_rad(xy, start_xy_m=[[0.0, 0.0]], start_heading_rad=[0.7])
    np.testing.assert_allclose(heading[0], [0.7, 0.7, 0.7])


def test_pruned_separation_is_exact_inside_the_cutoff_and_only_skips_far_pairs():
    rng = np.random.default_rng(11)
    t = np.arange(1, 31) * 0.1
    a = box_tracks(
        np.stack([rng.uniform(0, 12, (6, 1)) * t, np.zeros((6, 30))], -1), np.zeros((6, 30)), 4.8, 2.0
    )
    start, vel = rng.uniform([-30, -30], [50, 30], (80, 1, 2)), rng.uniform(-8, 8, (80, 1, 2))
    b = box_tracks(
        start + vel * t[None, :, None], rng.uniform(-3, 3, (80, 30)), rng.choice([0.8, 4.8, 12.0], 80), 2.0
    )
    scales = (0.8, 1.0, 1.2)
    full = sat_separation_m(a, b, scales)
    near = sat_separation_near_m(a, b, scales, cutoff_m=4.0, window_steps=7)
    kept = np.isfinite(near)
    np.testing.assert_allclose(near[kept], full[kept], atol=1e-5)
    assert np.all(full[~kept] > 4.0)
    assert (full <= 4.0).any() and (~kept).any()


def test_asking_for_some_pairs_only_gives_exactly_their_values():
    rng = np.random.default_rng(12)
    t = np.arange(1, 31) * 0.1
    a = box_tracks(rng.uniform(-10, 10, (5, 1, 2)) + rng.uniform(-6, 6, (5, 1, 2)) * t[None, :, None],
                   np.zeros((5, 30)), 4.8, 2.0)  # fmt: skip
    b = box_tracks(rng.uniform(-12, 12, (40, 1, 2)) + rng.uniform(-6, 6, (40, 1, 2)) * t[None, :, None],
                   rng.uniform(-3, 3, (40, 30)), 4.8, 2.0)  # fmt: skip
    wanted = rng.random((5, 40)) < 0.3
    every = sat_separation_near_m(a, b, (0.8, 1.0), cutoff_m=4.0)
    some = sat_separation_near_m(a, b, (0.8, 1.0), cutoff_m=4.0, pairs=wanted)
    assert np.array_equal(some[:, wanted], every[:, wanted])
    assert np.all(np.isinf(some[:, ~wanted])) and np.isfinite(every[:, ~wanted]).any()


@given(
    st.floats(0.0, 2 * np.pi),
    st.sampled_from([-1e-15, -1e-12, 0.0, 1e-12, 1e-15, 1e-6, -1e-6, 0.5, -0.5]),
    st.sampled_from([0.05, 0.0, 1.0]),
)
@settings(max_examples=100, deadline=None)
def test_moving_steps_are_decided_as_by_hypot_near_the_threshold(direction, rel, min_step):
    # Steps of lengths at and around the threshold, and non-finite ones.
    length = (min_step if min_step > 0 else 1e-3) * (1.0 + rel)
    dx = np.array([length * np.cos(direction), np.inf, np.nan, 0.0, -length])
    dy = np.array([length * np.sin(direction), 0.0, 1.0, 0.0, 0.0])
    np.testing.assert_array_equal(_longer_than(dx, dy, min_step), np.hypot(dx, dy) > min_step)
    xy = np.stack([np.cumsum(dx[[0, 3, 4]]), np.cumsum(dy[[0, 3, 4]])], -1)
    heading = path_headings_rad(xy[None], [[0.0, 0.0]], [0.3], min_step_m=min_step)
    # Reference: a plain loop keeping the heading of the last step longer than the threshold.
    expected, previous = [], np.zeros(2)
    current = 0.3
    for point in xy:
        step = point - previous
        if np.hypot(step[0], step[1]) > min_step:
            current = np.arctan2(step[1], step[0])
        expected.append(current)
        previous = point
    np.testing.assert_array_equal(heading[0], expected)
