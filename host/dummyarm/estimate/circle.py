"""Circle primitives of Section III-C: the Hough transform H (Algorithm 1), LS (eqs. 22-27), F (eq. 19).

The paper's ambiguities are resolved here (docs/method.md, "Ambiguities"):

- eq. 18 puts each point's candidate centres on the line through the point along its normal.
  We parametrise that line by the distance r along the unit normal n_i, c = x_i - r n_i, instead
  of by s (t = z + (s - x) tan psi), which degenerates as psi -> +-90 deg; every r in 1..rho
  then casts exactly one vote per point. n_i points from the centre to the point (outward).
- the normal of the grasp path is (cos psi, sin psi); the elbow path's normal is derived from
  the path itself (`path_normals`), since psi is the forearm's angle, not the humerus's.
- eq. 19's psi_c = arctan(|dz| / |dx|) folds the angle into [0, pi/2]; we use atan2.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass

import numpy as np
from scipy.linalg import lapack

from dummyarm.errors import DummyarmError
from dummyarm.estimate.numeric import correlation_time, eigvalsh, median

RHO_MM = 500  # eq. 17: no circle with a radius above rho
HOUGH_BIN_MM = 1.0  # eq. 16: the accumulator's grid in r, s and t (the paper's 1 mm)
_HASH_BITS = 14  # at least 2**14 buckets
FIXED_POINT_BITS = 16  # votes are computed on a 2**-16 mm lattice, exactly


@dataclass(frozen=True)
class Circle:
    """A circle in S (mm) and its support: HT votes of the winning cell, or LS's rms residual."""

    r_mm: float
    s_mm: float
    t_mm: float
    support: float


def check_points(xz_mm: np.ndarray, what: str, min_points: int = 3) -> np.ndarray:
    xz = np.asarray(xz_mm, dtype=float)
    if xz.ndim != 2 or xz.shape[1] != 2:
        raise DummyarmError(f"{what}: expected (N, 2) points, got shape {xz.shape}")
    if xz.shape[0] < min_points:
        raise DummyarmError(f"{what}: {xz.shape[0]} points, at least {min_points} are needed")
    if not np.isfinite(xz).all():
        raise DummyarmError(f"{what}: points contain NaN/inf")
    return xz


def _grid(rho_mm: float, bin_mm: float) -> int:
    """rho in bins: the search must end on the grid."""
    cells = round(rho_mm / bin_mm)
    if not (bin_mm > 0.0 and cells >= 1 and abs(cells * bin_mm - rho_mm) <= 1e-9 * rho_mm):
        raise DummyarmError(
            f"Hough transform: rho = {rho_mm:g} mm is not a whole number of {bin_mm:g} mm bins"
        )
    return int(cells)


def hough_circle(
    xz_mm: np.ndarray, normal: np.ndarray, rho_mm: float = RHO_MM, bin_mm: float = HOUGH_BIN_MM
) -> Circle:
    """H(P_x), Algorithm 1: the grid of eq. 16 (`bin_mm`), rho (eq. 17), centres on the normal (eq. 18).

    Point i votes for the cells (r, s, t) = (r, [x_i - r n_xi], [z_i - r n_zi]) for r = 1..rho
    in bins, where [.] rounds to the grid (half up), computed exactly in fixed point with positions
    (in bins) and normals first rounded to 2**-16: integer arithmetic makes the votes
    reproducible bit for bit. Returns the most voted cell; ties go to the smallest (r, s, t),
    as an argmax over A(r, s, t) does. Exact and O(N rho): the votes are hashed into buckets
    (a bucket's count bounds every cell in it) and only the buckets that can hold the maximum
    are counted exactly (`_most_voted`). With many points, only the radii that can hold the
    maximum are voted at all (`_slab_bounds`: a bound per few radii, from one vote per point).
    """
    xz = check_points(xz_mm, "Hough transform")
    n = np.asarray(normal, dtype=float)
    if n.shape != xz.shape or not np.isfinite(n).all():
        raise DummyarmError(f"Hough transform: normals must be finite with shape {xz.shape}, got {n.shape}")
    rho_mm = _grid(rho_mm, bin_mm)  # from here on every length is in bins
    one = 1 << FIXED_POINT_BITS
    p = np.rint(xz / bin_mm * one).astype(np.int64) + (one >> 1)  # + 1/2: floor() below rounds half up
    u = np.rint(n * one).astype(np.int64)
    s0 = int(p[:, 0].min() >> FIXED_POINT_BITS) - rho_mm - 1
    t0 = int(p[:, 1].min() >> FIXED_POINT_BITS) - rho_mm - 1
    width = int(p[:, 0].max() >> FIXED_POINT_BITS) + rho_mm + 2 - s0
    height = int(p[:, 1].max() >> FIXED_POINT_BITS) + rho_mm + 2 - t0
    span = int(np.abs(p).max()) + (rho_mm + SLAB_HALF) * one  # the slabs' middles reach rho + SLAB_HALF
    small = rho_mm * width * height < 2**31 and span < 2**31
    dtype = np.int32 if small else np.int64  # half the memory traffic on every realistic path
    p = p.astype(dtype)
    u = u.astype(dtype)
    # key = ((r - 1) * width + (s - s0)) * height + (t - t0): one integer per vote
    grid = (s0, t0, width, height)
    if xz.shape[0] < PRUNE_MIN_POINTS or int(np.abs(u).max()) > one:  # (normals longer than 1: no slabs)
        best = _most_voted(_vote_keys(p, u, np.arange(1, rho_mm + 1), grid))
    else:
        mid, bound = _slab_bounds(p, u, rho_mm)
        order = np.argsort(-bound, kind="stable")
        first, rest = np.sort(order[:FIRST_SLABS]), order[FIRST_SLABS:]
        best = _most_voted(_vote_keys(p, u, _slab_radii(mid[first], rho_mm), grid))
        rest = np.sort(rest[bound[rest] >= best[0]])  # the slabs that may hold a cell with as many votes
        if rest.size:
            more = _most_voted(_vote_keys(p, u, _slab_radii(mid[rest], rho_mm), grid), at_least=best[0])
            if more is not None and (more[0], -more[1]) > (best[0], -best[1]):
                best = more
    votes, key = best
    rest_idx, t_idx = divmod(key, height)
    r_idx, s_idx = divmod(rest_idx, width)
    b = bin_mm
    return Circle(float(r_idx + 1) * b, float(s_idx + s0) * b, float(t_idx + t0) * b, float(votes))


def _vote_keys(
    p: np.ndarray, u: np.ndarray, radii: np.ndarray, grid: tuple[int, int, int, int]
) -> np.ndarray:
    """Every vote's key at `radii` (bins), a radius a row: ((r - 1) width + s - s0) height + t - t0."""
    s0, t0, width, height = grid
    dtype = p.dtype.type
    r = radii.astype(dtype)[:, None]
    key, t = _centre_bins(p, u, r, FIXED_POINT_BITS)
    key *= dtype(height)
    key += t
    key += ((r - 1) * (width * height) - (s0 * height + t0)).astype(dtype)
    return key.ravel()


def _centre_bins(p: np.ndarray, u: np.ndarray, r: np.ndarray, shift: int) -> tuple[np.ndarray, np.ndarray]:
    """floor((p_i - r u_i) / 2**shift) per coordinate, (len(r), N) each: every point's centre at
    each radius of the column `r`, in fixed point (in the module's scratch arrays)."""
    dtype = p.dtype.type
    shape = (r.shape[0], p.shape[0])
    s = np.multiply(r, u[:, 0], out=scratch("key", shape, dtype))
    np.subtract(p[:, 0], s, out=s)
    s >>= shift
    t = np.multiply(r, u[:, 1], out=scratch("t", shape, dtype))
    np.subtract(p[:, 1], t, out=t)
    t >>= shift
    return s, t


def _most_voted(keys: np.ndarray, at_least: int = 1) -> tuple[int, int] | None:
    """(votes, key) of the most frequent key (ties: the smallest), or None if none has `at_least` votes.

    The keys are hashed into buckets (about 10 a bucket whatever their number, so the bound
    stays tight); a bucket's count bounds every key in it, so only the keys of buckets holding
    at least half the fullest's (or `at_least`) are counted exactly: when the best of them has
    that many, no key elsewhere can beat or tie it.
    """
    bits = max(_HASH_BITS, int(np.ceil(np.log2(keys.size / 10))))
    bucket = np.bitwise_and(
        keys, (1 << bits) - 1, out=scratch("bucket", keys.shape, np.intp), casting="unsafe"
    )
    counts = np.bincount(bucket, minlength=1 << bits)
    least = max(at_least, (int(counts.max()) + 1) // 2)
    vals, c = np.unique(keys[np.take(counts >= least, bucket)], return_counts=True)
    if not c.size or c.max() < least:
        if least == at_least:
            return None
        # the votes are spread thin: bound the best from below first, by the fullest bucket's best
        _, c = np.unique(keys[bucket == np.argmax(counts)], return_counts=True)
        least = max(at_least, int(c.max()))  # an exact count: no key can win with fewer votes
        vals, c = np.unique(keys[np.take(counts >= least, bucket)], return_counts=True)
        if not c.size or c.max() < least:
            return None
    i = int(np.argmax(c))  # unique() sorts, so the first maximum is the smallest key
    return int(c[i]), int(vals[i])


PRUNE_MIN_POINTS = 100  # fewer points vote faster all at once than through the slabs' bounds
SLAB_HALF = 4  # a slab: the 2 * SLAB_HALF + 1 consecutive radii about its middle, bounded together
SLAB_CELL_BITS = 3  # its bound's cells: 2**3 bins a side, at least 2 * SLAB_HALF
SLAB_FOLD_BITS = 4  # those cells folded onto a 16 x 16 torus per slab
FIRST_SLABS = 4  # the best-bounded slabs, voted first: their best cell's votes prune the rest


def _slab_bounds(p: np.ndarray, u: np.ndarray, rho: int) -> tuple[np.ndarray, np.ndarray]:
    """(middle radius of every slab of radii, a bound on the votes of any cell at its radii), in bins.

    Proof. Point i's vote at radius r is floor(Q_i(r)), with Q_i(r) = p_i - r u_i (in 2**-16 bins,
    floor per coordinate). Within a slab, |r - m| <= h (SLAB_HALF) of its middle m, and every
    fixed-point normal has |u_x|, |u_z| <= 1 (the caller checks), so Q_i(r) and Q_i(m) differ by
    at most h bins per coordinate, and so do their floors. Every point voting for a cell (r, s, t)
    of the slab therefore votes at m within [s - h, s + h] x [t - h, t + h]: 2h + 1 <= 9
    consecutive bins a side, which lie within two consecutive 8-bin cells (`SLAB_CELL_BITS`) a side.
    So the cell's votes are at most the most points any 2 x 2 block of those cells holds at m.
    Folding the cells onto a torus (their indices mod 16) only merges cells, which adds points to
    a block, never removes them: the folded blocks' maximum is still a bound. It costs one vote
    per point and slab.
    """
    dtype = p.dtype.type
    k = 2 * SLAB_HALF + 1
    mid = np.arange(SLAB_HALF + 1, rho + SLAB_HALF + 1, k, dtype=dtype)
    fold = (1 << SLAB_FOLD_BITS) - 1
    cs, ct = _centre_bins(p, u, mid[:, None], FIXED_POINT_BITS + SLAB_CELL_BITS)
    cs &= fold
    cs <<= SLAB_FOLD_BITS
    ct &= fold
    cs |= ct
    cs += (np.arange(mid.size, dtype=dtype) << (2 * SLAB_FOLD_BITS))[:, None]
    side = fold + 1
    cells = np.bincount(cs.ravel(), minlength=mid.size * side * side).reshape(mid.size, side, side)
    pairs = cells.copy()  # each cell with the next along s (on the torus) ...
    pairs[:, :-1] += cells[:, 1:]
    pairs[:, -1] += cells[:, 0]
    cells[:, :, :-1] = pairs[:, :, 1:]  # ... and those pairs with the next along t
    cells[:, :, -1] = pairs[:, :, 0]
    cells += pairs
    return mid, cells.reshape(mid.size, -1).max(axis=1)


def _slab_radii(mid: np.ndarray, rho: int) -> np.ndarray:
    """The radii 1..rho (in bins) of the slabs about `mid`, ascending when `mid` is."""
    r = (mid.astype(np.int64)[:, None] + np.arange(-SLAB_HALF, SLAB_HALF + 1)).ravel()
    return r[r <= rho]  # the middles start at SLAB_HALF + 1: no radius below 1


_SCRATCH = threading.local()  # per thread: the online estimator may vote while the CLI's thread does
SCRATCH_MAX_VOTES = 1 << 20  # elements (4-16 MB of buffers) kept between calls; larger ones are not kept


def scratch(name: str, shape: tuple[int, ...], dtype: type) -> np.ndarray:
    """An uninitialised array (the votes, the kernel's grids), reused from the last call when it is as large.

    The vote arrays are MBs: made afresh on every call, their pages are faulted in each time
    (the allocator hands such blocks back to the system), which cost more than the votes
    themselves (hough_circle 2.7 -> 1.0 ms at 300 points).
    """
    size = math.prod(shape)
    kept = getattr(_SCRATCH, name, None)
    if kept is not None and kept.dtype == dtype and kept.size >= size:
        return kept[:size].reshape(shape)
    out = np.empty(size, dtype)
    if size <= SCRATCH_MAX_VOTES:
        setattr(_SCRATCH, name, out)
    return out.reshape(shape)


def ls_circle(xz_mm: np.ndarray) -> Circle:
    """LS(P_x): the algebraic circle of eqs. 25-27 by the normal equations of eq. 24.

    The points are centred on their mean first (the normal equations of raw mm coordinates are
    badly conditioned); the circle is the same. Column by column, with V^T V and V^T w of eq. 24
    as dot products: on (N, 2) arrays numpy works a row (two values) at a time, and the dozen
    steps of this fit cost more in that overhead than in arithmetic.
    """
    xz = check_points(xz_mm, "least squares")
    n = xz.shape[0]
    x, z = xz[:, 0], xz[:, 1]
    mx, mz = float(x.sum()) / n, float(z.sum()) / n
    dx, dz = x - mx, z - mz
    w = dx * dx + dz * dz
    sx, sz = float(dx.sum()), float(dz.sum())  # V = [dx, dz, -1]
    sxz = float(dx @ dz)
    vtv = np.array([[float(dx @ dx), sxz, -sx], [sxz, float(dz @ dz), -sz], [-sx, -sz, float(n)]])
    *_, u, singular = lapack.dgesv(vtv, np.array([float(dx @ w), float(dz @ w), -float(w.sum())]))  # eq. 24
    if singular:
        raise DummyarmError("least squares: the points are collinear or coincide, no circle")
    u = u.tolist()
    s, t = u[0] / 2.0, u[1] / 2.0
    r2 = s * s + t * t - u[2]  # eq. 27
    if not math.isfinite(r2) or r2 <= 0.0:
        raise DummyarmError("least squares: the points do not describe a circle")
    r = math.sqrt(r2)
    ex, ez = dx - s, dz - t
    res = np.sqrt(ex * ex + ez * ez) - r
    rms = math.sqrt(float(res @ res) / n)
    return Circle(r, s + mx, t + mz, rms)


def centre_from_point(xz_mm: np.ndarray, normal: np.ndarray, r_mm: float) -> tuple[np.ndarray, np.ndarray]:
    """F(x_i, r*) of eq. 19: the centre r* behind each point along its normal, and its angle.

    Returns ((N, 2) centres, (N,) angle of the point seen from the centre by atan2).
    """
    centre = np.asarray(xz_mm, dtype=float) - r_mm * np.asarray(normal, dtype=float)
    dxz = xz_mm - centre
    return centre, np.arctan2(dxz[:, 1], dxz[:, 0])


def path_normals(xz_mm: np.ndarray, half: int = 5) -> tuple[np.ndarray, np.ndarray]:
    """Unit outward normals of a path sampled evenly along its length (the elbow path's eq. 18).

    The normal at point j is perpendicular to the chord from point j - half to j + half: on a
    circle that chord is exactly perpendicular to the radius through its middle point, so the
    normal is unbiased wherever both ends exist (a fitted derivative, such as a Savitzky-Golay
    filter's, is biased near the ends of the arc and shrank its span by about 2 deg). The first
    and last `half` points have no chord and are False in the returned mask. The normal is turned
    towards the convex side, found from the path's overall turning sense.
    """
    xz = np.asarray(xz_mm, dtype=float)
    n = xz.shape[0]
    normals = np.zeros_like(xz)
    mask = np.zeros(n, dtype=bool)
    if n < 2 * half + 1:
        return normals, mask
    chord = xz[2 * half :] - xz[: -2 * half]
    length = np.hypot(chord[:, 0], chord[:, 1])
    ok = length > 0
    mid = xz[n // 2]
    a, b = mid - xz[0], xz[-1] - mid
    sense = 1.0 if a[0] * b[1] - a[1] * b[0] >= 0 else -1.0  # counter-clockwise: centre on the left
    tangent = chord[ok] / length[ok, None]
    idx = np.arange(half, n - half)[ok]
    normals[idx] = sense * np.column_stack((tangent[:, 1], -tangent[:, 0]))
    mask[idx] = True
    return normals, mask


Residuals = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, float]


def circle_residuals(xz_mm: np.ndarray, circle: Circle, band_mm: float | None = None) -> Residuals:
    """(x offsets, z offsets from the centre, distances, residuals |x_i - c| - r, inlier mask, inliers' rms).

    Inliers: within 5 robust sigmas of the residuals' median, or with `band_mm` within that
    distance of the circle (HT's supporters). The rms is NaN with fewer than 4 inliers. Column
    by column: numpy loops over an (N, 2) array's rows two values at a time, and these are the
    same values.
    """
    xz = np.asarray(xz_mm, dtype=float)
    ex, ez = xz[:, 0] - circle.s_mm, xz[:, 1] - circle.t_mm
    dist = np.sqrt(ex * ex + ez * ez)
    res = dist - circle.r_mm
    if band_mm is None:
        off = np.abs(res - median(res))
        inl = off <= 5.0 * max(1.4826 * median(off), 0.05)
    else:
        inl = np.abs(res) <= band_mm
    ri = res[inl]
    rms = float(np.sqrt(ri @ ri / ri.size)) if ri.size >= 4 else float("nan")
    return ex, ez, dist, res, inl, rms


def circle_covariance(
    xz_mm: np.ndarray, circle: Circle, band_mm: float | None = None, residuals: Residuals | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """(cov of (r, s, t) in mm^2, the inliers' Jacobian d res / d (r, s, t)) of the geometric circle.

    Residuals |x_i - c| - r; samples beyond 5 robust sigmas are left out; the covariance is
    sigma^2 (J^T J)^-1 inflated by the residuals' correlation time in sample order (as the joint
    fit's), so a systematic misfit (a path that is not one circle) widens it. With `band_mm`
    only the points within that distance of the circle count (HT's supporters). `residuals`:
    `circle_residuals` of the same arguments, if the caller has them already. The covariance is
    infinite where the inliers do not determine the circle.
    """
    ex, ez, dist, res, inl, rms = residuals or circle_residuals(xz_mm, circle, band_mm)
    jac = np.empty((np.count_nonzero(inl), 3))
    if not math.isfinite(rms):
        return np.full((3, 3), np.inf), jac
    jac[:, 0] = -1.0
    neg_dist = -np.maximum(dist[inl], 1e-9)
    jx = np.divide(ex[inl], neg_dist)  # -(x_i - c) / |x_i - c|
    jz = np.divide(ez[inl], neg_dist)
    jac[:, 1], jac[:, 2] = jx, jz
    # J^T J from its columns' dot products (the first column is -1): contiguous, unlike J's
    sx, sz, sxz = -float(jx.sum()), -float(jz.sum()), float(jx @ jz)
    jtj = np.array([[float(jx.size), sx, sz], [sx, float(jx @ jx), sxz], [sz, sxz, float(jz @ jz)]])
    eig = eigvalsh(jtj)  # J^T J is symmetric: its condition number is its eigenvalues' ratio
    if not eig[0] > eig[-1] * 1e-12:
        return np.full((3, 3), np.inf), jac
    tau, _ = correlation_time(res[inl])
    return lapack.dgesv(jtj, _EYE3)[2] * (rms**2 * tau), jac


_EYE3 = np.eye(3)  # dgesv's right-hand side for an inverse (it does not overwrite it)


def thin_path(xz_mm: np.ndarray, min_step_mm: float = 2.0) -> np.ndarray:
    """Indices of a path's samples at least `min_step_mm` apart, walking along it.

    Where the path dwells (the ramps at the start and end of a lift) neighbouring samples with
    near-equal normals vote together at small radii and outvote the true circle; one vote per
    `min_step_mm` of path keeps every stretch's weight proportional to its length.
    """
    keep = [0]
    pts = np.asarray(xz_mm, dtype=float).tolist()  # Python floats: a loop over numpy scalars is slower
    lx, lz = pts[0]
    for i, (x, z) in enumerate(pts[1:], start=1):
        if math.hypot(x - lx, z - lz) >= min_step_mm:
            keep.append(i)
            lx, lz = x, z
    return np.asarray(keep)
