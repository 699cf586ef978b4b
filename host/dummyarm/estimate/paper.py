"""The paper's identification models: Upsilon_HT (eq. 20) and Upsilon_LS (eq. 28)."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import median_filter

from dummyarm.arm.path import GraspPath
from dummyarm.arm.pose import elbow_from_grasp, joint_angles
from dummyarm.errors import DummyarmError
from dummyarm.estimate.circle import (
    RHO_MM,
    Circle,
    circle_covariance,
    hough_circle,
    hough_circle_kernel,
    ls_circle,
    path_normals,
    thin_path,
)
from dummyarm.estimate.decimate import unwrapped_span
from dummyarm.estimate.faults import DEFAULT_GRASP_SLIP_MM, Z95, check_grasp_slip
from dummyarm.estimate.flags import DEFAULT_TOLERANCE_MM, decide, shoulder_radius_mm
from dummyarm.estimate.path import check_units, path_warnings, reduce_path
from dummyarm.estimate.result import EstimateResult

MIN_PSI_SPAN_RAD = np.deg2rad(5.0)  # below this the grasp path has no arc to fit a circle to
MIN_ELBOW_ARC_RAD = np.deg2rad(5.0)  # below this the elbow's arc is not used at all
MIN_ELBOW_ARC_POINTS = 10
ARC_STEP_MM = 1.0  # a slow elbow path is block-averaged to advance about this much per block
THIN_STEP_MM = 2.0  # then one point per this much path votes (equal weight per mm of arc)
KERNEL_MIN_MM = 1.0  # the elbow votes' spread in r at least (the 1 mm grid)
SUPPORT_BAND_MM = 3.0  # HT's grasp circle: the samples this close to it support it
L1_PLAUSIBLE_MM = (100.0, float(RHO_MM))  # outside this an elbow circle is not a humerus
REST_MM = 3.0  # elbow points this close to the resting elbow (plus 3 sigma of its scatter) do not vote


def check_grasp_arc(path: GraspPath) -> None:
    """Raise when the units are plainly wrong, or the path has no arc (a line, a point)."""
    check_units(path)
    span = unwrapped_span(path.psi_rad)
    if span < MIN_PSI_SPAN_RAD:
        raise DummyarmError(
            f"the path has no arc: the gripper angle psi spans only {np.rad2deg(span):.1f} deg "
            f"(at least {np.rad2deg(MIN_PSI_SPAN_RAD):.0f} deg are needed to identify the forearm)"
        )
    if float(np.ptp(path.x_mm)) + float(np.ptp(path.z_mm)) < 5.0:
        raise DummyarmError("the path has no arc: the grasp point moved less than 5 mm")


@dataclass(frozen=True)
class ElbowArc:
    """The elbow path prepared for voting: points 2 mm apart, normals where a chord exists."""

    points: np.ndarray  # (M, 2) mm
    normals: np.ndarray  # (M, 2), zero where `has_normal` is False
    has_normal: np.ndarray  # (M,) bool
    segments: int  # pieces the path was split into at time gaps
    index: np.ndarray  # (M,) the original sample each point sits at (for the l_h2 sensitivity)


def elbow_arc(t_s: np.ndarray, elbow_xz_mm: np.ndarray, gap_after: np.ndarray | None = None) -> ElbowArc:
    """The elbow path (eq. 21) made time-aware for H: split at gaps, robustly smoothed, resampled by length.

    1. Split at time gaps (`gap_after`, else found from t_s): nothing is interpolated across a
       gap; each piece is treated alone and their points vote together.
    2. Per piece, a 5-sample running median (a lone outlier cannot move the path), then block
       means of k samples, k chosen so a block advances about ARC_STEP_MM (a slow lift at 100 Hz
       moves the elbow hundredths of a mm per sample).
    3. Points within REST_MM (+ 3 sigma) of the resting elbow (the path's first 5 %) are left out.
    4. One point per THIN_STEP_MM of path (`thin_path`); normals from symmetric chords
       (`path_normals`), unbiased on a circle.
    """
    e = np.asarray(elbow_xz_mm, dtype=float)
    head = e[: max(5, e.shape[0] // 20)]
    rest = np.median(head, axis=0)
    scatter = 1.4826 * float(np.median(np.hypot(*(head - rest).T)))
    cuts = gap_starts(t_s) if gap_after is None else np.flatnonzero(gap_after) + 1
    pieces = np.split(np.arange(e.shape[0]), cuts)
    pts, idx, segs = [], [], 0
    for piece in pieces:
        if piece.size < 5:
            continue
        seg = median_filter(e[piece], size=(5, 1), mode="nearest")
        lag = min(20, seg.shape[0] - 1)
        step = np.hypot(*(seg[lag:] - seg[:-lag]).T) / lag
        speed = float(np.percentile(step, 95)) if step.size else 0.0
        k = max(1, int(ARC_STEP_MM / speed)) if speed > 0 else 1
        n = (seg.shape[0] // k) * k
        if n < k:
            continue
        blocks = seg[:n].reshape(-1, k, 2).mean(axis=1)
        bidx = piece[:n].reshape(-1, k)[:, k // 2]
        away = np.hypot(*(blocks - rest).T) > REST_MM + 3.0 * scatter
        blocks, bidx = blocks[away], bidx[away]
        if blocks.shape[0] < 2:
            continue
        keep = thin_path(blocks, THIN_STEP_MM)
        pts.append(blocks[keep])
        idx.append(bidx[keep])
        segs += 1
    if not pts:
        return ElbowArc(np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0, bool), 0, np.zeros(0, int))
    normals, has = zip(*(path_normals(p) for p in pts), strict=True)
    return ElbowArc(
        np.concatenate(pts), np.concatenate(normals), np.concatenate(has), segs, np.concatenate(idx)
    )


def gap_starts(t_s: np.ndarray) -> np.ndarray:
    """Indices where a new gap-free piece starts (after a gap in the sample times)."""
    from dummyarm.arm.path import gap_mask

    return np.flatnonzero(gap_mask(t_s)) + 1


def _elbow_sensitivity(
    points: np.ndarray,
    normal: np.ndarray,
    circle: Circle,
    inliers: np.ndarray,
    weight: np.ndarray | None = None,
) -> np.ndarray:
    """d(r, s, t)/d l_h2 of the elbow circle: the elbow points move by -n_i per mm of l_h2.

    With `weight`, point i moves by -weight_i n_i: a grasp slipping along the forearm by
    weight_i mm per mm of slip (faults.py's slip profile).
    """
    e = points[inliers] - np.array([circle.s_mm, circle.t_mm])
    u = e / np.maximum(np.hypot(e[:, 0], e[:, 1]), 1e-9)[:, None]
    jac = np.column_stack((-np.ones(u.shape[0]), -u))
    dres = -np.einsum("ij,ij->i", u, normal[inliers])
    if weight is not None:
        dres = dres * weight[inliers]
    return -np.linalg.lstsq(jac, dres, rcond=None)[0]


def _rise_progress(angle_rad: np.ndarray) -> np.ndarray:
    """0 at the elbow's rest (its first points), 1 at its largest rise about the shoulder."""
    rest = float(np.median(angle_rad[: max(1, angle_rad.size // 20)]))
    rise = np.abs(angle_rad - rest)
    return np.clip(rise / max(float(rise.max()), 1e-9), 0.0, 1.0)


def _identify(
    path: GraspPath,
    method: str,
    tolerance_mm: float = DEFAULT_TOLERANCE_MM,
    grasp_slip_mm: float = DEFAULT_GRASP_SLIP_MM,
) -> EstimateResult:
    grasp_slip_mm = check_grasp_slip(grasp_slip_mm)
    check_grasp_arc(path)
    t0 = time.perf_counter()
    work = reduce_path(path)
    xz = work.xz_mm
    grasp_circle = hough_circle(xz, work.normal) if method == "ht" else ls_circle(xz)
    l2 = grasp_circle.r_mm
    cov2, _, _ = circle_covariance(xz, grasp_circle, SUPPORT_BAND_MM if method == "ht" else None)
    var_l2 = float(cov2[0, 0]) + (1.0 / 12.0 if method == "ht" else 0.0)  # + the 1 mm grid
    l2_hw = Z95 * float(np.sqrt(var_l2))
    elbow = elbow_from_grasp(xz, work.psi_rad, l2)  # eq. 21
    warnings: list[str] = []
    l1 = sx = sz = float("nan")
    l1_hw = sh_hw = float("inf")
    arc_deg = 0.0
    blockers: list[str] = []
    cis: list[tuple[float, float] | None] = [None, None, None]
    if method == "ht":
        arc = elbow_arc(work.t_s, elbow, work.gap_after)
        pts, normal_of = arc.points, work.normal[arc.index] if arc.index.size else np.zeros((0, 2))
    else:  # eq. 28: LS over every elbow sample, as the paper writes it
        pts, normal_of = elbow, work.normal
        arc = None
    usable = pts.shape[0] >= MIN_ELBOW_ARC_POINTS and (arc is None or arc.has_normal.sum() >= 3)
    elbow_circle = None
    if usable:
        if method == "ht":
            coarse = hough_circle(pts[arc.has_normal], arc.normals[arc.has_normal])
            _, _, rms0 = circle_covariance(pts, coarse)
            width = max(KERNEL_MIN_MM, 2.0 * rms0) if np.isfinite(rms0) else KERNEL_MIN_MM
            elbow_circle = hough_circle_kernel(pts, coarse, width)
        else:
            try:
                elbow_circle = ls_circle(pts)
            except DummyarmError as e:
                blockers.append(str(e))
    if elbow_circle is not None:
        ang = np.unwrap(np.arctan2(pts[:, 1] - elbow_circle.t_mm, pts[:, 0] - elbow_circle.s_mm))
        arc_deg = float(np.rad2deg(np.ptp(ang)))
        l1, sx, sz = elbow_circle.r_mm, elbow_circle.s_mm, elbow_circle.t_mm
        cov1, inl, _ = circle_covariance(pts, elbow_circle)
        if np.isfinite(cov1).all():
            g = _elbow_sensitivity(pts, normal_of, elbow_circle, inl)
            cov1 = cov1 + np.outer(g, g) * var_l2
            # the grasp's slip along the forearm, which moves the elbow as l_h2 would, in
            # proportion to the rise (a consider term with the stated budget, as the fit's)
            g_slip = _elbow_sensitivity(pts, normal_of, elbow_circle, inl, _rise_progress(ang))
            cov1 = cov1 + np.outer(g_slip, g_slip) * (grasp_slip_mm / Z95) ** 2
            if method == "ht":
                cov1 = cov1 + np.eye(3) / 12.0
        l1_hw = Z95 * float(np.sqrt(cov1[0, 0]))
        sh_hw = shoulder_radius_mm(cov1[1:, 1:])
        cis = [(l1 - l1_hw, l1 + l1_hw)] + [
            (c - Z95 * float(np.sqrt(cov1[k, k])), c + Z95 * float(np.sqrt(cov1[k, k])))
            for k, c in ((1, sx), (2, sz))
        ]
        if np.rad2deg(MIN_ELBOW_ARC_RAD) > arc_deg:
            blockers.append(f"the elbow moved along an arc of only {arc_deg:.1f} deg; lift the elbow further")
        if not L1_PLAUSIBLE_MM[0] <= l1 <= L1_PLAUSIBLE_MM[1]:
            # a tiny circle through the resting elbow's cluster fits it well and means nothing
            blockers.append(
                f"l_h1 = {l1:.0f} mm is no humerus ({L1_PLAUSIBLE_MM[0]:.0f}-{L1_PLAUSIBLE_MM[1]:.0f} mm): "
                "the elbow path is not one circle about a shoulder"
            )
    elif not blockers:
        blockers.append(
            f"the elbow hardly left its rest ({pts.shape[0]} points 2 mm apart); lift the elbow further"
        )
    f2 = decide(method, "l_h2", l2_hw, tolerance_mm)
    if not f2.determined:  # eqs. 20/28 derive the elbow path from l_h2: nothing after it can be trusted
        blockers.append("l_h2, from which the elbow path is derived (eq. 21), is not determined")
    f1 = decide(method, "l_h1", l1_hw, tolerance_mm, blockers)
    fs = decide(method, "shoulder", sh_hw, tolerance_mm, blockers)
    if not np.isfinite(l1) or (blockers and np.rad2deg(MIN_ELBOW_ARC_RAD) > arc_deg):
        l1 = sx = sz = float("nan")
        cis = [None, None, None]
    for f in (f1, f2, fs):
        if not f.determined:
            warnings.append(f.reason)
    if arc is not None and arc.segments > 1:
        warnings.append(
            f"the elbow path was split into {arc.segments} pieces at time gaps (not interpolated)"
        )
    warnings.extend(path_warnings(path))
    if np.isfinite(sx):
        elbow_t, q1, q2 = joint_angles(path.xz_mm, path.psi_rad, l2, np.array([sx, sz]))
    else:
        elbow_t = elbow_from_grasp(path.xz_mm, path.psi_rad, l2)
        q1 = q2 = np.full(len(path), np.nan)
    runtime = time.perf_counter() - t0
    if method == "ht" and max(l1 if np.isfinite(l1) else 0.0, l2) >= RHO_MM:
        warnings.append(f"a radius reached rho = {RHO_MM} mm: the circle may be larger than the search")
    return EstimateResult(
        method=method,
        l1_mm=l1,
        l2_mm=l2,
        shoulder_x_mm=sx,
        shoulder_z_mm=sz,
        elbow_xz_mm=elbow_t,
        q1_rad=q1,
        q2_rad=q2,
        runtime_s=runtime,
        l1_ci95_mm=cis[0],
        l2_ci95_mm=(l2 - l2_hw, l2 + l2_hw),
        shoulder_x_ci95_mm=cis[1],
        shoulder_z_ci95_mm=cis[2],
        l1_determined=f1.determined,
        l2_determined=f2.determined,
        shoulder_determined=fs.determined,
        reasons={"l1": f1.reason, "l2": f2.reason, "shoulder": fs.reason},
        tolerance_mm=tolerance_mm,
        warnings=tuple(warnings),
        diagnostics={
            "elbow_arc_deg": arc_deg,
            "grasp_support": grasp_circle.support,
            "l1_halfwidth_mm": l1_hw,
            "l2_halfwidth_mm": l2_hw,
            "shoulder_radius_mm": sh_hw,
            "grasp_slip_mm": grasp_slip_mm,
        },
    )


def estimate_ht(
    path: GraspPath, tolerance_mm: float = DEFAULT_TOLERANCE_MM, grasp_slip_mm: float = DEFAULT_GRASP_SLIP_MM
) -> EstimateResult:
    """Upsilon_HT, eq. 20: l_h2 = H(grasp path), l_h1 = H(elbow path by eq. 21), shoulder = F (eq. 19).

    H is Algorithm 1 (`circle.hough_circle`): the grasp path votes along psi. Deviations on the
    elbow path, each documented in docs/method.md ("Ambiguities"): the path is made time-aware
    and resampled by length (`elbow_arc`), its normals come from symmetric chords, Algorithm 1's
    winner is refined by eq. 13 voted without normals with each vote spread in r
    (`circle.hough_circle_kernel`), and the shoulder is the winning circle's centre. The plain
    Algorithm 1 is kept in tests/support/reference_ht.py. Flags and intervals: `flags`; the
    intervals allow for a grasp slip of `grasp_slip_mm` along the forearm (faults.py).
    """
    return _identify(path, "ht", tolerance_mm, grasp_slip_mm)


def estimate_ls(
    path: GraspPath, tolerance_mm: float = DEFAULT_TOLERANCE_MM, grasp_slip_mm: float = DEFAULT_GRASP_SLIP_MM
) -> EstimateResult:
    """Upsilon_LS, eq. 28: l_h2 = LS(grasp path), l_h1 = LS(elbow path), shoulder = F (eq. 19).

    LS is the algebraic circle fit of eqs. 22-27 (`circle.ls_circle`) over every sample, as in
    the paper: the lifting phase is not on the forearm's circle, which biases l_h2 (Table 1),
    and eq. 21 carries that error into the elbow path (docs/reproduction.md measures how much).
    The shoulder is the centre of eq. 27's elbow circle.
    """
    return _identify(path, "ls", tolerance_mm, grasp_slip_mm)
