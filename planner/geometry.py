"""Oriented footprint boxes and a blocked float32 separating-axis test.

Collision is rectangle overlap; clearance is the conservative separating-axis gap: the largest
projected separation over the four box axes. It is a lower bound of the Euclidean distance between
the rectangles and is zero exactly when they overlap, so a clearance penalty built on it never
understates proximity. The test is written for throughput: every term of the four projections is
computed once per box pair and reused for all footprint scales (a uniform scale only multiplies the
radii), and the work is blocked into chunks of candidate rows with preallocated buffers.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ingest.typing import NDArrayBool, NDArrayFloat

# A step shorter than this leaves the heading unchanged: headings of nearly stationary actors are noise.
MIN_HEADING_STEP_M = 0.05


def box_corners_m(
    center_xy_m: npt.ArrayLike, heading_rad: npt.ArrayLike, length_m: npt.ArrayLike, width_m: npt.ArrayLike
) -> NDArrayFloat:
    """Corners (..., 4, 2) of boxes with centers (..., 2), headings (...) and sizes broadcastable to (...).

    Order: front-left, rear-left, rear-right, front-right (counter-clockwise).
    """
    center = np.asarray(center_xy_m, dtype=np.float64)
    heading = np.asarray(heading_rad, dtype=np.float64)
    half_l = 0.5 * np.asarray(length_m, dtype=np.float64)
    half_w = 0.5 * np.asarray(width_m, dtype=np.float64)
    cos, sin = np.cos(heading), np.sin(heading)
    local = np.array([[1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0], [1.0, -1.0]])
    lx = local[:, 0] * half_l[..., None]  # (..., 4)
    ly = local[:, 1] * half_w[..., None]
    x = center[..., None, 0] + lx * cos[..., None] - ly * sin[..., None]
    y = center[..., None, 1] + lx * sin[..., None] + ly * cos[..., None]
    return np.stack([x, y], axis=-1)


def path_headings_rad(
    xy_m: npt.ArrayLike,
    start_xy_m: npt.ArrayLike,
    start_heading_rad: npt.ArrayLike,
    min_step_m: float = MIN_HEADING_STEP_M,
) -> NDArrayFloat:
    """Headings (..., T) of paths (..., T, 2) from their displacement.

    The first displacement is taken from the observed position `start_xy_m` (..., 2). A step shorter
    than `min_step_m` keeps the previous heading; before the first real step the observed heading
    `start_heading_rad` (...) is used, so a stationary actor keeps its observed orientation.
    """
    xy = np.asarray(xy_m, dtype=np.float64)
    start = np.broadcast_to(np.asarray(start_xy_m, dtype=np.float64)[..., None, :], xy.shape[:-2] + (1, 2))
    steps = np.diff(np.concatenate([start, xy], axis=-2), axis=-2)  # (..., T, 2)
    raw = np.arctan2(steps[..., 1], steps[..., 0])
    moving = np.hypot(steps[..., 0], steps[..., 1]) > min_step_m
    t_index = np.arange(xy.shape[-2])
    last_moving = np.maximum.accumulate(np.where(moving, t_index, -1), axis=-1)
    filled = np.take_along_axis(raw, np.maximum(last_moving, 0), axis=-1)
    fallback = np.broadcast_to(np.asarray(start_heading_rad, dtype=np.float64)[..., None], filled.shape)
    return np.where(last_moving >= 0, filled, fallback)


@dataclass(frozen=True)
class BoxTracks:
    """N box tracks over T steps, at unit footprint scale, in the dtype the test runs in.

    Shapes: x_m, y_m, cos, sin (N, T); half_length_m, half_width_m (N, 1).
    """

    x_m: npt.NDArray[np.floating]
    y_m: npt.NDArray[np.floating]
    cos: npt.NDArray[np.floating]
    sin: npt.NDArray[np.floating]
    half_length_m: npt.NDArray[np.floating]
    half_width_m: npt.NDArray[np.floating]

    @property
    def n_tracks(self) -> int:
        """Number of tracks N."""
        return int(self.x_m.shape[0])

    @property
    def n_steps(self) -> int:
        """Number of steps T."""
        return int(self.x_m.shape[1])


def box_tracks(
    center_xy_m: npt.ArrayLike,
    heading_rad: npt.ArrayLike,
    length_m: npt.ArrayLike,
    width_m: npt.ArrayLike,
    dtype: npt.DTypeLike = np.float32,
) -> BoxTracks:
    """Pack tracks: centers (N, T, 2), headings (N, T), sizes (N,) into a BoxTracks."""
    center = np.asarray(center_xy_m, dtype=np.float64)
    heading = np.asarray(heading_rad, dtype=np.float64)
    if center.ndim != 3 or center.shape[-1] != 2 or heading.shape != center.shape[:2]:
        raise ValueError(
            f"box tracks need centers (N, T, 2) and headings (N, T); got {center.shape}, {heading.shape}"
        )
    n = center.shape[0]
    length = np.broadcast_to(np.asarray(length_m, dtype=np.float64), (n,))
    width = np.broadcast_to(np.asarray(width_m, dtype=np.float64), (n,))
    return BoxTracks(
        x_m=np.ascontiguousarray(center[..., 0], dtype=dtype),
        y_m=np.ascontiguousarray(center[..., 1], dtype=dtype),
        cos=np.cos(heading).astype(dtype),
        sin=np.sin(heading).astype(dtype),
        half_length_m=(0.5 * length).astype(dtype)[:, None],
        half_width_m=(0.5 * width).astype(dtype)[:, None],
    )


def concat_tracks(parts: Sequence[BoxTracks]) -> BoxTracks:
    """Stack several BoxTracks along the track axis."""
    return BoxTracks(
        *(np.concatenate([getattr(p, f) for p in parts], axis=0) for f in BoxTracks.__dataclass_fields__)
    )


def sat_separation_m(
    a: BoxTracks, b: BoxTracks, scales: Sequence[float] = (1.0,), chunk_rows: int = 5
) -> npt.NDArray[np.floating]:
    """Signed separating-axis separation (S, Na, Nb, T) of every a-track against every b-track.

    For footprint scale s (applied to both boxes) the value is the maximum over the four axes of
    |d . u| - s (r_a(u) + r_b(u)): positive means separated by at least that much (a lower bound of
    the Euclidean distance), <= 0 means the rectangles overlap. Rows of `a` are processed in chunks
    of `chunk_rows` with reused buffers so temporaries stay cache-sized.
    """
    if a.n_steps != b.n_steps:
        raise ValueError(f"box tracks differ in steps: {a.n_steps} vs {b.n_steps}")
    dtype = np.result_type(a.x_m.dtype, b.x_m.dtype)
    scale_arr = np.asarray(scales, dtype=dtype)
    out = np.empty((len(scale_arr), a.n_tracks, b.n_tracks, a.n_steps), dtype=dtype)
    if a.n_tracks == 0 or b.n_tracks == 0:
        return out
    rows = max(1, min(chunk_rows, a.n_tracks))
    shape = (rows, b.n_tracks, a.n_steps)
    buf = [np.empty(shape, dtype=dtype) for _ in range(12)]
    bx, by, bc, bs = b.x_m[None], b.y_m[None], b.cos[None], b.sin[None]
    neg_bs = -bs
    bhl, bhw = b.half_length_m[None], b.half_width_m[None]
    for start in range(0, a.n_tracks, rows):
        stop = min(start + rows, a.n_tracks)
        n = stop - start
        dx, dy, cd, sd, pax, pay, pbx, pby, rax, ray, rbx, tmp = (x[:n] for x in buf)
        ax, ay = a.x_m[start:stop, None], a.y_m[start:stop, None]
        ac, asn = a.cos[start:stop, None], a.sin[start:stop, None]
        ahl, ahw = a.half_length_m[start:stop, None], a.half_width_m[start:stop, None]
        np.subtract(bx, ax, out=dx)
        np.subtract(by, ay, out=dy)
        # |cos| and |sin| of the relative heading.
        np.multiply(ac, bc, out=cd)
        np.multiply(asn, bs, out=tmp)
        np.add(cd, tmp, out=cd)
        np.abs(cd, out=cd)
        np.multiply(ac, bs, out=sd)
        np.multiply(asn, bc, out=tmp)
        np.subtract(sd, tmp, out=sd)
        np.abs(sd, out=sd)
        # Projections of the center offset on a's and b's axes.
        _abs_dot(dx, dy, ac, asn, pax, tmp)
        _abs_dot(dy, dx, ac, np.negative(asn), pay, tmp)
        _abs_dot(dx, dy, bc, bs, pbx, tmp)
        _abs_dot(dy, dx, bc, neg_bs, pby, tmp)
        # Radius sums at unit scale: own half extent plus the other box's projected half extents.
        _radius(ahl, bhl, bhw, cd, sd, rax, tmp)
        _radius(ahw, bhl, bhw, sd, cd, ray, tmp)
        _radius(bhl, ahl, ahw, cd, sd, rbx, tmp)
        rby = buf[11][:n]  # tmp is free again after the last radius
        _radius(bhw, ahl, ahw, sd, cd, rby, dx)
        for k, s in enumerate(scale_arr):
            res = out[k, start:stop]
            np.multiply(rax, s, out=dy)
            np.subtract(pax, dy, out=res)
            for proj, rad in ((pay, ray), (pbx, rbx), (pby, rby)):
                np.multiply(rad, s, out=dy)
                np.subtract(proj, dy, out=dy)
                np.maximum(res, dy, out=res)
    return out


def _abs_dot(
    u: np.ndarray, v: np.ndarray, cu: np.ndarray, cv: np.ndarray, out: np.ndarray, tmp: np.ndarray
) -> None:
    """In place: out = |u cu + v cv| with broadcasting."""
    np.multiply(u, cu, out=out)
    np.multiply(v, cv, out=tmp)
    np.add(out, tmp, out=out)
    np.abs(out, out=out)


def _radius(
    own: np.ndarray,
    hl: np.ndarray,
    hw: np.ndarray,
    c1: np.ndarray,
    c2: np.ndarray,
    out: np.ndarray,
    tmp: np.ndarray,
) -> None:
    """In place: out = own + hl c1 + hw c2 (half extents projected on one axis)."""
    np.multiply(c1, hl, out=out)
    np.multiply(c2, hw, out=tmp)
    np.add(out, tmp, out=out)
    np.add(out, own, out=out)


def sat_overlap_gap(
    a: BoxTracks, b: BoxTracks, scale: float = 1.0, chunk_rows: int = 5
) -> tuple[NDArrayBool, npt.NDArray[np.floating]]:
    """Overlap flags (Na, Nb, T) and conservative gaps (Na, Nb, T), >= 0, at one footprint scale."""
    sep = sat_separation_m(a, b, (scale,), chunk_rows)[0]
    return sep <= 0, np.maximum(sep, 0)


def _window_boxes(t: BoxTracks, window: int, reach: np.ndarray) -> np.ndarray:
    """Axis-aligned bounds (N, W, 4) of each track's centers per window of steps, grown by `reach` (N,)."""
    n, steps = t.x_m.shape
    n_win = -(-steps // window)
    pad = n_win * window - steps
    x = np.pad(t.x_m, ((0, 0), (0, pad)), mode="edge").reshape(n, n_win, window)
    y = np.pad(t.y_m, ((0, 0), (0, pad)), mode="edge").reshape(n, n_win, window)
    r = reach[:, None]
    return np.stack([x.min(-1) - r, y.min(-1) - r, x.max(-1) + r, y.max(-1) + r], axis=-1)


def sat_separation_near_m(
    a: BoxTracks, b: BoxTracks, scales: Sequence[float], cutoff_m: float, window_steps: int = 10
) -> npt.NDArray[np.floating]:
    """Like `sat_separation_m`, but pairs certainly separated by more than `cutoff_m` read +inf.

    For costs that saturate beyond a distance (the clearance margin): per window of steps, a pair
    whose center bounds, grown by sqrt(2) (bounding radii at the largest scale + cutoff), do not
    touch is skipped; the test runs on the remaining (pair, window) blocks only.
    """
    if a.n_steps != b.n_steps:
        raise ValueError(f"box tracks differ in steps: {a.n_steps} vs {b.n_steps}")
    dtype = np.result_type(a.x_m.dtype, b.x_m.dtype)
    scale_arr = np.asarray(scales, dtype=dtype)
    steps = a.n_steps
    out = np.full((len(scale_arr), a.n_tracks, b.n_tracks, steps), np.inf, dtype=dtype)
    if a.n_tracks == 0 or b.n_tracks == 0:
        return out
    # The SAT separation is at least |d| / sqrt(2) - (R_a + R_b) (R: bounding radii; the larger of
    # the projections of d on a's two orthogonal axes is >= |d| / sqrt(2)), so a pair whose centers
    # stay sqrt(2) (cutoff + R_a + R_b) apart in x or y is separated by more than the cutoff.
    s_max = float(scale_arr.max())
    ra = np.sqrt(2.0) * (s_max * np.hypot(a.half_length_m[:, 0], a.half_width_m[:, 0]) + cutoff_m)
    rb = np.sqrt(2.0) * s_max * np.hypot(b.half_length_m[:, 0], b.half_width_m[:, 0])
    wa, wb = _window_boxes(a, window_steps, ra), _window_boxes(b, window_steps, rb)
    touch = (
        (wa[:, None, :, 0] <= wb[None, :, :, 2])
        & (wb[None, :, :, 0] <= wa[:, None, :, 2])
        & (wa[:, None, :, 1] <= wb[None, :, :, 3])
        & (wb[None, :, :, 1] <= wa[:, None, :, 3])
    )  # (Na, Nb, W)
    i, j, w = np.nonzero(touch)
    if i.size == 0:
        return out
    t = np.minimum(w[:, None] * window_steps + np.arange(window_steps)[None, :], steps - 1)  # (P, window)
    # Flat indices once; np.take on raveled arrays is much cheaper than 2-D fancy indexing.
    lin_a, lin_b = i[:, None] * steps + t, j[:, None] * steps + t
    lin_out = (i[:, None] * b.n_tracks + j[:, None]) * steps + t

    def take(arr: np.ndarray, lin: np.ndarray) -> np.ndarray:
        return np.take(arr.reshape(-1), lin)

    dx = take(b.x_m, lin_b) - take(a.x_m, lin_a)
    dy = take(b.y_m, lin_b) - take(a.y_m, lin_a)
    ac, asn, bc, bs = take(a.cos, lin_a), take(a.sin, lin_a), take(b.cos, lin_b), take(b.sin, lin_b)
    cd = np.abs(ac * bc + asn * bs)
    sd = np.abs(ac * bs - asn * bc)
    ahl, ahw, bhl, bhw = a.half_length_m[i], a.half_width_m[i], b.half_length_m[j], b.half_width_m[j]
    proj = (
        np.abs(dx * ac + dy * asn),
        np.abs(dy * ac - dx * asn),
        np.abs(dx * bc + dy * bs),
        np.abs(dy * bc - dx * bs),
    )
    rad = (
        ahl + bhl * cd + bhw * sd,
        ahw + bhl * sd + bhw * cd,
        bhl + ahl * cd + ahw * sd,
        bhw + ahl * sd + ahw * cd,
    )
    flat_out = out.reshape(len(scale_arr), -1)
    for k, s in enumerate(scale_arr):
        sep = proj[0] - s * rad[0]
        for p, r in zip(proj[1:], rad[1:], strict=True):
            np.maximum(sep, p - s * r, out=sep)
        flat_out[k, lin_out] = sep
    return out
