"""Polyline helpers for building lanes: resampling, lateral offsets, Bezier turns, headings.

All polylines are (P, 2) float arrays in metres; arc lengths are cumulative from the first point.
"""

from __future__ import annotations

from itertools import pairwise

import numpy as np

from records.arrays import NDArrayFloat


def arc_length_m(polyline_m: NDArrayFloat) -> NDArrayFloat:
    """(P,) cumulative arc length of a (P, 2) polyline, starting at 0."""
    step_m = np.hypot(*np.diff(polyline_m, axis=0).T)
    return np.concatenate([[0.0], np.cumsum(step_m)])


def resample(polyline_m: NDArrayFloat, spacing_m: float) -> NDArrayFloat:
    """Resample a (P, 2) polyline to evenly spaced points (end point kept) so geometry is comparable."""
    s_m = arc_length_m(polyline_m)
    n_points = max(int(np.ceil(s_m[-1] / spacing_m)) + 1, 2)
    s_new = np.linspace(0.0, s_m[-1], n_points)
    return np.stack(
        [np.interp(s_new, s_m, polyline_m[:, 0]), np.interp(s_new, s_m, polyline_m[:, 1])], axis=1
    )


def tangents(polyline_m: NDArrayFloat) -> NDArrayFloat:
    """(P, 2) unit tangent per point (central differences; one-sided at the ends)."""
    d = np.gradient(polyline_m, axis=0)
    return d / np.maximum(np.hypot(d[:, 0], d[:, 1])[:, None], 1e-9)


def left_normals(polyline_m: NDArrayFloat) -> NDArrayFloat:
    """(P, 2) unit normals pointing to the left of the travel direction."""
    t = tangents(polyline_m)
    return np.stack([-t[:, 1], t[:, 0]], axis=1)


def left_normals_joined(polylines_m: list[NDArrayFloat]) -> NDArrayFloat:
    """`left_normals` of each polyline (each >= 2 points), concatenated: one gradient for all of them.

    Central differences inside each polyline are those of the concatenation; the two ends of each
    are redone one-sided, so every value equals `left_normals` of its own polyline exactly.
    """
    joined = np.concatenate(polylines_m)
    lengths = np.array([len(p) for p in polylines_m])
    first = np.concatenate([[0], np.cumsum(lengths)[:-1]])
    last = first + lengths - 1
    d = np.gradient(joined, axis=0)
    d[first] = joined[first + 1] - joined[first]
    d[last] = joined[last] - joined[last - 1]
    t = d / np.maximum(np.hypot(d[:, 0], d[:, 1])[:, None], 1e-9)
    return np.stack([-t[:, 1], t[:, 0]], axis=1)


def offset(polyline_m: NDArrayFloat, lateral_m: float) -> NDArrayFloat:
    """Shift a polyline sideways; positive `lateral_m` is to the left of travel."""
    return polyline_m + lateral_m * left_normals(polyline_m)


def straight(
    start_m: NDArrayFloat, heading_rad: float, length_m: float, spacing_m: float = 10.0
) -> NDArrayFloat:
    """(P, 2) straight polyline from `start_m` along `heading_rad`."""
    n_points = max(int(np.ceil(length_m / spacing_m)) + 1, 2)
    s_m = np.linspace(0.0, length_m, n_points)
    return start_m[None, :] + s_m[:, None] * np.array([np.cos(heading_rad), np.sin(heading_rad)])[None, :]


def arc(
    start_m: NDArrayFloat, heading_rad: float, length_m: float, radius_m: float, spacing_m: float = 5.0
) -> NDArrayFloat:
    """(P, 2) circular arc; positive `radius_m` bends left, negative bends right."""
    n_points = max(int(np.ceil(length_m / spacing_m)) + 1, 2)
    s_m = np.linspace(0.0, length_m, n_points)
    psi = heading_rad + s_m / radius_m
    x = start_m[0] + radius_m * (np.sin(psi) - np.sin(heading_rad))
    y = start_m[1] - radius_m * (np.cos(psi) - np.cos(heading_rad))
    return np.stack([x, y], axis=1)


def cubic_bezier(
    start_m: NDArrayFloat,
    start_heading_rad: float,
    end_m: NDArrayFloat,
    end_heading_rad: float,
    spacing_m: float = 2.0,
) -> NDArrayFloat:
    """(P, 2) smooth connector between two lane ends, tangent to both (turns through an intersection)."""
    chord_m = float(np.hypot(*(end_m - start_m)))
    handle_m = 0.4 * chord_m
    p1 = start_m + handle_m * np.array([np.cos(start_heading_rad), np.sin(start_heading_rad)])
    p2 = end_m - handle_m * np.array([np.cos(end_heading_rad), np.sin(end_heading_rad)])
    u = np.linspace(0.0, 1.0, 64)[:, None]
    curve = (1 - u) ** 3 * start_m + 3 * (1 - u) ** 2 * u * p1 + 3 * (1 - u) * u**2 * p2 + u**3 * end_m
    return resample(curve, spacing_m)


def split_by_length(polyline_m: NDArrayFloat, piece_lengths_m: list[float]) -> list[NDArrayFloat]:
    """Cut a polyline into consecutive pieces of the given lengths (last piece takes the remainder)."""
    s_m = arc_length_m(polyline_m)
    cuts = np.concatenate([[0.0], np.cumsum(piece_lengths_m)])
    cuts[-1] = s_m[-1]
    pieces = []
    for a_m, b_m in pairwise(cuts):
        inside = (s_m > a_m + 0.05) & (s_m < b_m - 0.05)  # no near-duplicate points at the cuts
        s_piece = np.concatenate([[a_m], s_m[inside], [b_m]])
        pieces.append(
            np.stack(
                [np.interp(s_piece, s_m, polyline_m[:, 0]), np.interp(s_piece, s_m, polyline_m[:, 1])], axis=1
            )
        )
    return pieces


def wrap_angle(angle_rad: NDArrayFloat | float) -> NDArrayFloat:
    """Wrap angles to (-pi, pi]."""
    return np.mod(np.asarray(angle_rad) + np.pi, 2 * np.pi) - np.pi
