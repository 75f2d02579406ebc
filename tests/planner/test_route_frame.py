"""Frenet frame of route centerlines."""

import numpy as np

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
