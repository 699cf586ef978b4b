"""Decimation by arc length: a long recording becomes points spaced evenly along its path.

The estimators weight every sample alike, so a path decimated by time would weight each place
by how long the robot stayed there: a pause before the lift, or a slow stretch, would outweigh
the lift itself. Here every output point stands for the same length of path, whatever the
time spent on it, as HT's own resampling of the elbow path does (`elbow.elbow_arc`).

1. Consecutive samples are averaged in small time blocks (about PRE_BLOCKS_PER_BIN per output
   point), so the per-point work below runs over tens of thousands of blocks, not millions of
   rows, and the noise per block is low; blocks never straddle a gap.
2. A block joins the current stretch while it lies within `step` of the stretch's first block,
   in (x, z, PSI_LENGTH_MM * psi); otherwise, or after a gap, it opens the next stretch. A robot
   at rest fills one stretch however long it rests. `step` is NOISE_SIGMAS times the blocks'
   scatter, so noise alone does not open stretches (it grows if there are too many).
3. Arc length finer than the noise cannot be told from rest, but the estimators gain from more
   points (HT's intervals count them): each stretch is split into the same number of bins of
   consecutive blocks, as many as `max_bins` allows. A rest thus weighs what `step` mm of
   moving path weighs (about a millimetre), not what its duration would.
4. Each bin is the mean of its samples (time, x, z and the unwrapped psi).

Work is linear in the rows, and every temporary is a chunk of CHUNK_ROWS rows or a few values
per block: memory beyond the input's own columns is bounded.
"""

from __future__ import annotations

import numpy as np

PRE_BLOCKS_PER_BIN = 4
PSI_LENGTH_MM = 100.0  # a turn of psi counts as the arc it moves a point this far along the forearm
NOISE_SIGMAS = 5.0
CHUNK_ROWS = 1 << 20
STEP_GROWTH = 1.25  # the least growth of `step` between passes when there are too many bins


def _block_sums(cols: list[np.ndarray], starts: np.ndarray, n: int) -> np.ndarray:
    """(blocks, len(cols)) sums of each column over blocks [starts[k], starts[k + 1]), in chunks."""
    out = np.empty((starts.size, len(cols)))
    bounds = np.append(starts, n)
    k = 0
    while k < starts.size:
        # the blocks whose samples fit in one chunk (at least one block)
        k1 = max(k + 1, int(np.searchsorted(bounds, bounds[k] + CHUNK_ROWS, side="right")) - 1)
        k1 = min(k1, starts.size)
        a, b = int(bounds[k]), int(bounds[k1])
        local = starts[k:k1] - a
        for j, c in enumerate(cols):
            out[k:k1, j] = np.add.reduceat(c[a:b], local)
        k = k1
    return out


def unwrap(angle_rad: np.ndarray) -> np.ndarray:
    """np.unwrap(angle_rad) of a 1-D array: the same values, and the input itself when no step reaches pi.

    A path sampled at 100 Hz never turns by pi between samples, and np.unwrap's corrections are
    then all zero; the test costs a few calls, np.unwrap about fifteen. Where some steps do reach
    pi (atan2's angles crossing +-pi), only those few steps are corrected, each by np.unwrap's
    own arithmetic (its corrections elsewhere are zeros, which leave its cumulative sum as it
    is). A NaN takes np.unwrap's way.
    """
    if angle_rad.size < 2:
        return angle_rad
    dd = angle_rad[1:] - angle_rad[:-1]  # np.diff's values
    size = np.abs(dd)
    if size.max() < np.pi:  # False with a NaN
        return angle_rad
    if angle_rad.ndim != 1 or not np.isfinite(dd).all():
        return np.unwrap(angle_rad)
    jumps = np.flatnonzero(size >= np.pi)
    out = np.array(angle_rad, dtype=float)
    total = 0.0
    ends = [*(jumps + 1).tolist(), out.size]
    for k, step in enumerate(dd[jumps].tolist()):
        mod = (step + np.pi) % (2.0 * np.pi) - np.pi  # np.mod as Python's % (the divisor's sign)
        if mod == -np.pi and step > 0.0:
            mod = np.pi
        total += mod - step  # the cumulative sum of the corrections, in np.cumsum's order
        out[ends[k] : ends[k + 1]] += total
    return out


def unwrap_chunked(psi_rad: np.ndarray) -> np.ndarray:
    """np.unwrap over the whole array, computed a chunk at a time (temporaries bounded)."""
    if psi_rad.size <= CHUNK_ROWS:
        return unwrap(psi_rad)
    out = np.empty_like(psi_rad, dtype=float)
    offset = 0.0
    for a in range(0, psi_rad.size, CHUNK_ROWS):
        lo = max(a - 1, 0)
        seg = np.unwrap(psi_rad[lo : a + CHUNK_ROWS])
        if a:
            offset = out[a - 1] - seg[0]
            seg = seg[1:]
        out[a : a + CHUNK_ROWS] = seg + offset
    return out


def unwrapped_span(angle_rad: np.ndarray) -> float:
    """np.ptp(np.unwrap(angle_rad)) (rad), a chunk at a time and without the unwrapped array."""
    if not angle_rad.size:
        return 0.0
    if angle_rad.size <= CHUNK_ROWS:
        u = unwrap(angle_rad)
        return float(u.max()) - float(u.min())
    lo, hi = np.inf, -np.inf
    last: float | None = None  # the unwrapped value of the previous chunk's last angle
    for a in range(0, angle_rad.size, CHUNK_ROWS):
        if last is None:
            u = np.unwrap(angle_rad[:CHUNK_ROWS])
        else:  # unwrap from the previous angle on, then shift onto its unwrapped value
            u = np.unwrap(angle_rad[a - 1 : a + CHUNK_ROWS])
            u = u[1:] + (last - u[0])
        last = float(u[-1])
        lo, hi = min(lo, float(u.min())), max(hi, float(u.max()))
    return hi - lo


def _scatter(points: np.ndarray) -> float:
    """The blocks' noise (mm, all coordinates together) from their second differences.

    A smooth motion's second difference is tiny, noise's is sqrt(6) sigma: the robust spread of
    the second differences over sqrt(6) is the noise whether the robot moves or rests.
    """
    if points.shape[0] < 3:
        return 0.0
    d2 = points[2:] - 2.0 * points[1:-1] + points[:-2]
    mad = np.median(np.abs(d2 - np.median(d2, axis=0)), axis=0)
    return float(np.sqrt(np.sum((1.4826 * mad) ** 2) / 6.0))


def _greedy_bins(points: np.ndarray, new_piece: np.ndarray, step_mm: float) -> list[int]:
    """Indices of the blocks that open a bin: a block farther than step_mm from the bin's first one."""
    starts = [0]
    ax, az, ap = points[0]
    step2 = step_mm * step_mm
    for i, ((x, z, p), new) in enumerate(zip(points.tolist(), new_piece.tolist(), strict=True)):
        if new or (x - ax) ** 2 + (z - az) ** 2 + (p - ap) ** 2 >= step2:
            if i:
                starts.append(i)
            ax, az, ap = x, z, p
    return starts


def _split(stretches: np.ndarray, n_blocks: int, per_stretch: int) -> np.ndarray:
    """The first block of each bin: every stretch cut into per_stretch runs of blocks (fewer if short)."""
    size = np.diff(np.append(stretches, n_blocks))
    k = np.minimum(size, max(per_stretch, 1))
    first = np.repeat(stretches, k)
    part = np.arange(first.size) - np.repeat(np.cumsum(k) - k, k)
    return first + (part * np.repeat(size, k)) // np.repeat(k, k)


def arc_length_means(
    t_s: np.ndarray,
    x_mm: np.ndarray,
    z_mm: np.ndarray,
    psi_rad: np.ndarray,
    gap_after: np.ndarray,
    max_bins: int,
) -> tuple[np.ndarray, np.ndarray, float]:
    """(bins, 4) means of (t, x, z, unwrapped psi) per bin, the gap mask between bins, and `step` (mm).

    `gap_after` (N - 1,) marks the steps that are gaps; the returned mask marks the bins a gap
    follows, so what comes after never shares a bin or a smoothing window with what came before.
    """
    n = t_s.size
    psi = unwrap_chunked(psi_rad)
    gap_starts = np.flatnonzero(gap_after) + 1
    m = max(1, n // (PRE_BLOCKS_PER_BIN * max_bins))
    starts = np.union1d(np.arange(0, n, m), gap_starts)
    sums = _block_sums([t_s, x_mm, z_mm, psi], starts, n)
    counts = np.diff(np.append(starts, n)).astype(float)
    means = sums / counts[:, None]
    points = means[:, 1:] * np.array([1.0, 1.0, PSI_LENGTH_MM])
    new_piece = np.isin(starts, gap_starts)
    step = max(NOISE_SIGMAS * _scatter(points), 1e-9)
    while True:
        stretches = np.asarray(_greedy_bins(points, new_piece, step))
        if stretches.size <= max_bins:
            break
        step *= max(STEP_GROWTH, stretches.size / max_bins)
    bins = _split(stretches, starts.size, max_bins // stretches.size)
    bin_sums = np.add.reduceat(sums, bins, axis=0)
    bin_counts = np.add.reduceat(counts, bins)
    gaps_between = new_piece[bins[1:]]
    return bin_sums / bin_counts[:, None], gaps_between, step
