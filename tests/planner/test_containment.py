"""The edge-organised crossing-number test agrees with shapely."""

import numpy as np
import shapely

from planner.containment import points_in_any_polygon, points_in_polygon

from .factories import curved_centerline, lane_polygon, offset_polyline


def test_points_in_curved_lane_polygons_match_shapely():
    rng = np.random.default_rng(0)
    lanes = [lane_polygon(offset_polyline(curved_centerline(30.0, arc_rad=2.5), o)) for o in (0.0, 3.6)]
    points = rng.uniform([-15, -10], [35, 45], size=(4000, 2))
    ours = points_in_any_polygon(points, lanes)
    theirs = np.zeros(len(points), dtype=bool)
    for lane in lanes:
        theirs |= shapely.contains_xy(shapely.Polygon(lane), points[:, 0], points[:, 1])
    np.testing.assert_array_equal(ours, theirs)
    assert 0 < ours.sum() < len(points)


def test_concave_polygon_and_horizontal_edges():
    u_shape = np.array([[0, 0], [3, 0], [3, 3], [2, 3], [2, 1], [1, 1], [1, 3], [0, 3]], dtype=float)
    pts = np.array([[0.5, 2.0], [1.5, 2.0], [2.5, 2.0], [1.5, 0.5], [4.0, 0.5], [-1, 2]])
    np.testing.assert_array_equal(points_in_polygon(pts, u_shape), [True, False, True, True, False, False])
