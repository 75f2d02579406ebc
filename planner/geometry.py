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

from records.arrays import NDArrayBool, NDArrayFloat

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
    start = np.broadcast_to(np.asarray(start_xy_m, dtype=np.float64), xy.shape[:-2] + (2,))
    n_steps = xy.shape[-2]
    # Steps per coordinate into contiguous arrays (strided (..., T, 2) components make hypot slow).
    step_x, step_y = np.empty(xy.shape[:-1]), np.empty(xy.shape[:-1])
    for k, step in enumerate((step_x, step_y)):
        np.subtract(xy[..., :1, k], start[..., None, k], out=step[..., :1])
        np.subtract(xy[..., 1:, k], xy[..., :-1, k], out=step[..., 1:])
    raw = np.arctan2(step_y, step_x)
    moving = _longer_than(step_x, step_y, min_step_m)
    t_index = np.arange(n_steps)
    last_moving = np.maximum.accumulate(np.where(moving, t_index, -1), axis=-1)
    # The heading at the last moving step, gathered through flat indices.
    filled = raw
    if raw.size:
        row_start = (np.arange(raw.size // n_steps) * n_steps).reshape(raw.shape[:-1] + (1,))
        filled = np.take(raw.reshape(-1), row_start + np.maximum(last_moving, 0))
    fallback = np.broadcast_to(np.asarray(start_heading_rad, dtype=np.float64)[..., None], filled.shape)
    return np.where(last_moving >= 0, filled, fallback)


def _longer_than(dx: npt.NDArray[np.floating], dy: npt.NDArray[np.floating], length_m: float) -> NDArrayBool:
    """hypot(dx, dy) > length_m, elementwise, with the slow hypot only near the threshold.

    The squared length decides every step clearly (relative 1e-9) away from the threshold; those
    within it, and non-finite ones, get the exact comparison.
    """
    if length_m <= 0:
        longer_all: NDArrayBool = np.hypot(dx, dy) > length_m
        return longer_all
    squared = dx * dx + dy * dy
    longer = squared > (length_m * (1.0 + 1e-9)) ** 2
    unclear = ~longer & ~(squared < (length_m * (1.0 - 1e-9)) ** 2)
    if unclear.any():
        longer[unclear] = np.hypot(dx[unclear], dy[unclear]) > length_m
    return longer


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
    a: BoxTracks, b: BoxTracks, scales: Sequence[float] | NDArrayFloat = (1.0,), chunk_rows: int = 5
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


def _window_extremes(values: np.ndarray, window: int) -> tuple[np.ndarray, np.ndarray]:
    """Per-window minimum and maximum (N, W) of values (N, W * window), one offset at a time.

    A reduction over a short last axis is slow in numpy; folding the `window` strided columns into
    a running minimum/maximum is several times faster and gives the same values.
    """
    n = values.shape[0]
    folded = values.reshape(n, -1, window)
    low, high = folded[..., 0].copy(), folded[..., 0].copy()
    for k in range(1, window):
        np.minimum(low, folded[..., k], out=low)
        np.maximum(high, folded[..., k], out=high)
    return low, high


def _padded_steps(values: np.ndarray, padded_steps: int) -> np.ndarray:
    """Extend values (N, T) to (N, padded_steps) by repeating the last step (no copy without padding)."""
    pad = padded_steps - values.shape[1]
    return values if pad == 0 else np.pad(values, ((0, 0), (0, pad)), mode="edge")


def _window_boxes(t: BoxTracks, window: int, reach: np.ndarray) -> tuple[np.ndarray, ...]:
    """Axis-aligned center bounds x_min, y_min, x_max, y_max (each (N, W)) per window, grown by reach (N,).

    Bounds of each track's centers over each window of steps.
    """
    padded = -(-t.n_steps // window) * window
    x_lo, x_hi = _window_extremes(_padded_steps(t.x_m, padded), window)
    y_lo, y_hi = _window_extremes(_padded_steps(t.y_m, padded), window)
    r = reach[:, None]
    return x_lo - r, y_lo - r, x_hi + r, y_hi + r


def sat_separation_near_m(
    a: BoxTracks,
    b: BoxTracks,
    scales: Sequence[float] | NDArrayFloat,
    cutoff_m: float,
    window_steps: int = 10,
    pairs: NDArrayBool | None = None,
) -> npt.NDArray[np.floating]:
    """Like `sat_separation_m`, but pairs certainly separated by more than `cutoff_m` read +inf.

    For costs that saturate beyond a distance (the clearance margin): per window of steps, a pair
    whose center bounds, grown by sqrt(2) (bounding radii at the largest scale + cutoff), do not
    touch is skipped; the test runs on the remaining (pair, window) blocks only, gathered as whole
    windows of contiguous steps (the same arithmetic as `sat_separation_m`, so the same values).
    `pairs` (Na, Nb), when given, says which pairs are wanted at all; the others read +inf too.
    """
    if a.n_steps != b.n_steps:
        raise ValueError(f"box tracks differ in steps: {a.n_steps} vs {b.n_steps}")
    dtype = np.result_type(a.x_m.dtype, b.x_m.dtype)
    scale_arr = np.asarray(scales, dtype=dtype)
    steps, n_a, n_b = a.n_steps, a.n_tracks, b.n_tracks
    if n_a == 0 or n_b == 0:
        return np.full((len(scale_arr), n_a, n_b, steps), np.inf, dtype=dtype)
    n_win = -(-steps // window_steps)
    padded = n_win * window_steps
    # The SAT separation is at least |d| / sqrt(2) - (R_a + R_b) (R: bounding radii; the larger of
    # the projections of d on a's two orthogonal axes is >= |d| / sqrt(2)), so a pair whose centers
    # stay sqrt(2) (cutoff + R_a + R_b) apart in x or y is separated by more than the cutoff.
    s_max = float(scale_arr.max())
    ra = np.sqrt(2.0) * (s_max * np.hypot(a.half_length_m[:, 0], a.half_width_m[:, 0]) + cutoff_m)
    rb = np.sqrt(2.0) * s_max * np.hypot(b.half_length_m[:, 0], b.half_width_m[:, 0])
    (ax0, ay0, ax1, ay1), (bx0, by0, bx1, by1) = (
        _window_boxes(a, window_steps, ra),
        _window_boxes(b, window_steps, rb),
    )
    touch = np.less_equal(ax0[:, None], bx1[None])  # (Na, Nb, W)
    scratch = np.empty_like(touch)
    for lo, hi in ((bx0[None], ax1[:, None]), (ay0[:, None], by1[None]), (by0[None], ay1[:, None])):
        np.less_equal(lo, hi, out=scratch)
        np.logical_and(touch, scratch, out=touch)
    if pairs is not None:
        if np.shape(pairs) != (n_a, n_b):
            raise ValueError(f"pairs must be ({n_a}, {n_b}), got {np.shape(pairs)}")
        np.logical_and(touch, np.asarray(pairs, dtype=bool)[:, :, None], out=touch)
    out = np.full((len(scale_arr), n_a * n_b * n_win, window_steps), np.inf, dtype=dtype)
    i, j, w = np.nonzero(touch)
    if i.size:
        _near_blocks(a, b, scale_arr, i, j, w, window_steps, out)
    out = out.reshape(len(scale_arr), n_a, n_b, padded)
    return out if padded == steps else np.ascontiguousarray(out[..., :steps])


def _near_blocks(
    a: BoxTracks,
    b: BoxTracks,
    scale_arr: np.ndarray,
    i: np.ndarray,
    j: np.ndarray,
    w: np.ndarray,
    window: int,
    out: np.ndarray,
) -> None:
    """SAT separations of the (a-track i, b-track j, window w) blocks (P,) into out (S, Na Nb W, window).

    Windows are gathered as whole rows of `window` steps (tracks padded by repeating the last step),
    and every intermediate lives in one of a few (P, window) buffers.
    """
    dtype = out.dtype
    n_win = -(-a.n_steps // window)
    padded = n_win * window
    row_a, row_b = i * n_win + w, j * n_win + w

    def rows(values: np.ndarray, index: np.ndarray) -> np.ndarray:
        return np.take(_padded_steps(values, padded).reshape(-1, window), index, axis=0).astype(
            dtype, copy=False
        )

    ax, ay, ac, asn = (rows(v, row_a) for v in (a.x_m, a.y_m, a.cos, a.sin))
    dx, dy, bc, bs = (rows(v, row_b) for v in (b.x_m, b.y_m, b.cos, b.sin))
    np.subtract(dx, ax, out=dx)
    np.subtract(dy, ay, out=dy)
    tmp = ax  # ax and ay are free again: reuse them as scratch
    cd, sd = np.multiply(ac, bc), np.multiply(ac, bs)
    np.multiply(asn, bs, out=tmp)
    np.add(cd, tmp, out=cd)
    np.abs(cd, out=cd)
    np.multiply(asn, bc, out=tmp)
    np.subtract(sd, tmp, out=sd)
    np.abs(sd, out=sd)
    proj = [np.empty_like(dx) for _ in range(4)]
    for k, (u, v, cu, cv, minus) in enumerate(
        ((dx, dy, ac, asn, False), (dy, dx, ac, asn, True), (dx, dy, bc, bs, False), (dy, dx, bc, bs, True))
    ):
        np.multiply(u, cu, out=proj[k])
        np.multiply(v, cv, out=tmp)
        (np.subtract if minus else np.add)(proj[k], tmp, out=proj[k])
        np.abs(proj[k], out=proj[k])
    ahl, ahw = a.half_length_m[i].astype(dtype, copy=False), a.half_width_m[i].astype(dtype, copy=False)
    bhl, bhw = b.half_length_m[j].astype(dtype, copy=False), b.half_width_m[j].astype(dtype, copy=False)
    rad = [ac, asn, bc, bs]  # the direction cosines are no longer needed: reuse them for the radii
    for r, (own, hl, hw, c1, c2) in zip(
        rad,
        ((ahl, bhl, bhw, cd, sd), (ahw, bhl, bhw, sd, cd), (bhl, ahl, ahw, cd, sd), (bhw, ahl, ahw, sd, cd)),
        strict=True,
    ):
        np.multiply(hl, c1, out=r)
        np.add(own, r, out=r)
        np.multiply(hw, c2, out=tmp)
        np.add(r, tmp, out=r)
    row_out = (i * b.n_tracks + j) * n_win + w
    sep = dx  # the offsets are no longer needed
    for k, s in enumerate(scale_arr):
        np.multiply(rad[0], s, out=sep)
        np.subtract(proj[0], sep, out=sep)
        for p, r in zip(proj[1:], rad[1:], strict=True):
            np.multiply(r, s, out=tmp)
            np.subtract(p, tmp, out=tmp)
            np.maximum(sep, tmp, out=sep)
        out[k, row_out] = sep
