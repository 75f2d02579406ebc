"""Frenet frame of route centerlines."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.route_frame import frenet_to_xy, project_to_route, route_frame

from .factories import curved_centerline, straight_centerline


def test_straight_route_roundtrip():
    frame = route_frame(straight_centerline(start_x_m=-10.0))
    s, d = project_to_route(frame, [3.0, 1.5])
    np.testing.assert_allclose([s, d], [13.0, 1.5], atol=1e-9)
    np.testing.assert_allclose(
        frenet_to_xy(frame, np.array([13.0]), np.array([1.5]))[0], [3.0, 1.5], atol=1e-9
    )


def test_extension_past_the_end_is_straight():
    frame = route_frame(straight_centerline(length_m=20.0, start_x_m=0.0))
    xy = frenet_to_xy(frame, np.array([25.0, 30.0]), np.array([0.0, -1.0]))
    np.testing.assert_allclose(xy, [[25.0, 0.0], [30.0, -1.0]], atol=1e-9)


def test_curved_route_offsets_are_perpendicular_and_left_positive():
    frame = route_frame(curved_centerline(radius_m=30.0, arc_rad=1.5))
    s = np.linspace(15.0, 35.0, 5)
    center = frenet_to_xy(frame, s, np.zeros_like(s))
    left = frenet_to_xy(frame, s, np.full_like(s, 1.0))
    np.testing.assert_allclose(np.linalg.norm(left - center, axis=1), 1.0, rtol=1e-9)
    # The arc turns left around (0, 30): the left offset is closer to the turn center.
    assert np.all(np.linalg.norm(left - [0, 30], axis=1) < np.linalg.norm(center - [0, 30], axis=1))


@settings(max_examples=25, deadline=None)
@given(radius_m=st.floats(5.0, 60.0), arc_rad=st.floats(0.5, 2.5), left=st.booleans())
def test_arc_length_is_true_arc_length_on_curves(radius_m, arc_rad, left):
    """Equal steps of s are equal steps along the centerline, so constant speed stays constant."""
    frame = route_frame(curved_centerline(radius_m=radius_m, arc_rad=arc_rad, straight_m=15.0, left=left))
    s = np.arange(0.0, frame.length_m, 0.5)
    xy = frenet_to_xy(frame, s, np.zeros_like(s))
    np.testing.assert_allclose(np.hypot(*np.diff(xy, axis=0).T), 0.5, rtol=2e-3)
    for k in range(0, len(s), 7):
        s_back, d_back = project_to_route(frame, xy[k])
        np.testing.assert_allclose([s_back, d_back], [s[k], 0.0], atol=2e-3)
