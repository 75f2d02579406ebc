"""Frenet coordinates along a route centerline: arc length s and signed lateral offset d (left > 0).

Candidate kinematics are finite differences of positions, and jerk amplifies a position wiggle by
1/dt^3: a piecewise-linear centerline (heading jumps at vertices) or centimetre noise in map vertices
would reject every offset candidate. So the centerline is resampled every 1 m, smoothed with a
Gaussian of 2 m, and evaluated as a uniform cubic B-spline (C2: continuous heading and curvature).
Smoothing and the spline both cut corners, so the spline parameter is not arc length on a curve (5%
slow at a 6 m radius): s is mapped to the parameter through a table of the spline's own arc length,
else a constant-speed profile would slow through every turn and show spurious acceleration and jerk.
Beyond either end the route continues along its end tangent; map containment then decides.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from records.arrays import NDArrayFloat

RESAMPLE_SPACING_M = 1.0
SMOOTHING_SIGMA_M = 2.0
_MIN_SEGMENT_M = 1e-6
_ARC_SAMPLES_PER_SPACING = 8  # spline samples per control interval for the arc-length table


@dataclass(frozen=True)
class RouteFrame:
    """Control points (P, 2) about `spacing_m` apart, and the spline's arc length s at parameters u.

    `table_u` (K,) are spline parameters (control-point index units) and `table_s_m` (K,) the arc
    length of the spline from u = 0 to each; `table_xy_m` (K, 2) the spline's points there.
    """

    control_m: NDArrayFloat
    spacing_m: float
    table_u: NDArrayFloat
    table_s_m: NDArrayFloat
    table_xy_m: NDArrayFloat

    @property
    def length_m(self) -> float:
        """Arc length of the spline between its first and last control parameter."""
        return float(self.table_s_m[-1])


def route_frame(
    centerline_m: npt.ArrayLike, spacing_m: float = RESAMPLE_SPACING_M, sigma_m: float = SMOOTHING_SIGMA_M
) -> RouteFrame:
    """Build the Frenet frame of a centerline (P, 2); repeated points are dropped."""
    line = np.asarray(centerline_m, dtype=np.float64)
    if line.ndim != 2 or line.shape[1] != 2:
        raise ValueError(f"centerline must be (P, 2), got {line.shape}")
    seg = np.hypot(*np.diff(line, axis=0).T)
    line = line[np.concatenate([[True], seg > _MIN_SEGMENT_M])]
    if len(line) < 2:
        raise ValueError("centerline needs at least two distinct points")
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(line, axis=0).T))])
    n = max(2, int(np.floor(s[-1] / spacing_m)) + 1)
    grid = np.arange(n) * spacing_m
    pts = np.stack([np.interp(grid, s, line[:, 0]), np.interp(grid, s, line[:, 1])], axis=1)
    control = _gaussian_smooth(pts, sigma_m / spacing_m)
    table_u = np.linspace(0.0, len(control) - 1, (len(control) - 1) * _ARC_SAMPLES_PER_SPACING + 1)
    table_xy, _ = _evaluate_at_u(control, spacing_m, table_u)
    table_s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(table_xy, axis=0).T))])
    return RouteFrame(control, spacing_m, table_u, table_s, table_xy)


def _gaussian_smooth(pts: NDArrayFloat, sigma_samples: float) -> NDArrayFloat:
    """Smooth (P, 2) samples, padding by point reflection so straight ends stay straight."""
    half = int(np.ceil(3 * sigma_samples))
    if half == 0 or len(pts) < 3:
        return pts
    half = min(half, len(pts) - 1)
    k = np.exp(-0.5 * (np.arange(-half, half + 1) / sigma_samples) ** 2)
    k /= k.sum()
    head = 2 * pts[0] - pts[half:0:-1]
    tail = 2 * pts[-1] - pts[-2 : -half - 2 : -1]
    padded = np.concatenate([head, pts, tail])
    return np.stack([np.convolve(padded[:, i], k, mode="valid") for i in range(2)], axis=1)


def project_to_route(frame: RouteFrame, xy_m: npt.ArrayLike) -> tuple[float, float]:
    """(s, d) of one point (2,): arc length of the nearest point of the frame, and the signed offset."""
    p = np.asarray(xy_m, dtype=np.float64)
    a, b = frame.table_xy_m[:-1], frame.table_xy_m[1:]
    ab = b - a
    seg_len2 = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-12)
    u = np.clip(np.einsum("ij,ij->i", p - a, ab) / seg_len2, 0.0, 1.0)
    foot = a + u[:, None] * ab
    k = int(np.argmin(np.hypot(*(p - foot).T)))
    s = frame.table_s_m[k] + u[k] * (frame.table_s_m[k + 1] - frame.table_s_m[k])
    pos, tan = _evaluate(frame, np.array([s]))
    offset = p - pos[0]
    return float(s), float(tan[0, 0] * offset[1] - tan[0, 1] * offset[0])


def frenet_to_xy(frame: RouteFrame, s_m: npt.ArrayLike, d_m: npt.ArrayLike) -> NDArrayFloat:
    """Cartesian points (..., 2) at arc lengths s (...) and lateral offsets d (...) (left positive)."""
    s = np.asarray(s_m, dtype=np.float64)
    d = np.broadcast_to(np.asarray(d_m, dtype=np.float64), s.shape).reshape(-1)
    pos, tan = _evaluate(frame, s.reshape(-1))
    normal = np.stack([-tan[:, 1], tan[:, 0]], axis=-1)
    return (pos + d[:, None] * normal).reshape(*s.shape, 2)


def _evaluate(frame: RouteFrame, s: NDArrayFloat) -> tuple[NDArrayFloat, NDArrayFloat]:
    """Positions (n, 2) and unit tangents (n, 2) at arc lengths s (n,), linear past the ends."""
    inside_s = np.clip(s, 0.0, frame.length_m)
    pos, tan = _evaluate_at_u(
        frame.control_m, frame.spacing_m, np.interp(inside_s, frame.table_s_m, frame.table_u)
    )
    pos = pos + (s - inside_s)[:, None] * tan
    return pos, tan


def _evaluate_at_u(
    ctrl: NDArrayFloat, spacing_m: float, u: NDArrayFloat
) -> tuple[NDArrayFloat, NDArrayFloat]:
    """The uniform cubic B-spline of control points (P, 2) at parameters u (n,), linear past the ends."""
    padded = np.concatenate([2 * ctrl[:1] - ctrl[1:2], ctrl, 2 * ctrl[-1:] - ctrl[-2:-1]])
    u_max = len(ctrl) - 1
    inside = np.clip(u, 0.0, u_max)
    seg = np.minimum(np.floor(inside).astype(np.int64), u_max - 1)
    t = (inside - seg)[:, None]
    c0, c1, c2, c3 = (padded[seg + k] for k in range(4))
    t2, t3 = t * t, t * t * t
    omt = 1.0 - t
    pos = (omt**3 * c0 + (3 * t3 - 6 * t2 + 4) * c1 + (-3 * t3 + 3 * t2 + 3 * t + 1) * c2 + t3 * c3) / 6.0
    der = (-(omt**2) * c0 + (3 * t2 - 4 * t) * c1 + (-3 * t2 + 2 * t + 1) * c2 + t2 * c3) / 2.0
    tan = der / np.maximum(np.hypot(der[:, 0], der[:, 1]), 1e-12)[:, None]
    pos = pos + ((u - inside) * spacing_m)[:, None] * tan
    return pos, tan
