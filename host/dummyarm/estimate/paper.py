"""The paper's identification models: Upsilon_HT (eq. 20) and Upsilon_LS (eq. 28)."""

from __future__ import annotations

import abc
import math
from dataclasses import dataclass

import numpy as np

from dummyarm.arm.path import MIN_GAP_S, GraspPath
from dummyarm.arm.pose import elbow_from_grasp, joint_angles, wrap_rad
from dummyarm.errors import DummyarmError
from dummyarm.estimate.circle import (
    HOUGH_BIN_MM,
    RHO_MM,
    Circle,
    Residuals,
    circle_covariance,
    circle_residuals,
    hough_circle,
    ls_circle,
)
from dummyarm.estimate.decimate import unwrap
from dummyarm.estimate.elbow import ElbowArc, elbow_arc
from dummyarm.estimate.faults import DEFAULT_GRASP_SLIP_MM, Z95, check_grasp_slip
from dummyarm.estimate.flags import DEFAULT_TOLERANCE_MM, decide, shoulder_radius_mm
from dummyarm.estimate.kernel import hough_circle_kernel
from dummyarm.estimate.model import PlanarArm
from dummyarm.estimate.numeric import lstsq, median
from dummyarm.estimate.path import checked_extents, extent, path_warnings, reduce_path
from dummyarm.estimate.result import PlanarResult, build_result, timed

MIN_PSI_SPAN_RAD = np.deg2rad(5.0)  # below this the grasp path has no arc to fit a circle to
MIN_ELBOW_ARC_RAD = np.deg2rad(5.0)  # below this the elbow's arc is not used at all
DEG_PER_RAD = 180.0 / math.pi  # np.rad2deg multiplies by this, as the Python floats below do
MIN_ELBOW_ARC_DEG = MIN_ELBOW_ARC_RAD * DEG_PER_RAD
MIN_ELBOW_ARC_POINTS = 10
SUPPORT_BAND_MM = 3.0  # HT's grasp circle: the samples this close to it support it
L1_PLAUSIBLE_MM = (100.0, float(RHO_MM))  # outside this an elbow circle is not a humerus


def check_grasp_arc(path: GraspPath) -> None:
    """Raise when the units are plainly wrong, or the path has no arc (a line, a point)."""
    span, extent_mm = checked_extents(path)  # psi's unwrapped span, x's extent + z's
    if span < MIN_PSI_SPAN_RAD:
        raise DummyarmError(
            f"the path has no arc: the gripper angle psi spans only {np.rad2deg(span):.1f} deg "
            f"(at least {np.rad2deg(MIN_PSI_SPAN_RAD):.0f} deg are needed to identify the forearm)"
        )
    if extent_mm < 5.0:
        raise DummyarmError("the path has no arc: the grasp point moved less than 5 mm")


def _elbow_sensitivity(
    jac: np.ndarray, inliers: np.ndarray, normal: np.ndarray, weight: np.ndarray
) -> np.ndarray:
    """(3, 2): d(r, s, t)/d l_h2 of the elbow circle, and d(r, s, t)/d slip.

    The elbow points move by -n_i per mm of l_h2, and by -weight_i n_i per mm of a grasp slipping
    along the forearm (faults.py's slip profile); both solved in one least-squares call. `jac`:
    the elbow circle's Jacobian on its `inliers` (`circle_covariance`), whose columns 1-2 are -u_i,
    the unit vectors from the centre.
    """
    dres = jac[:, 1] * normal[:, 0][inliers] + jac[:, 2] * normal[:, 1][inliers]  # -u_i . n_i
    rhs = np.empty((dres.size, 2))
    rhs[:, 0] = dres
    np.multiply(dres, weight[inliers], out=rhs[:, 1])
    return -lstsq(jac, rhs)


def _rise_progress(angle_rad: np.ndarray) -> np.ndarray:
    """0 at the elbow's rest (its first points), 1 at its largest rise about the shoulder."""
    rest = median(angle_rad[: max(1, angle_rad.size // 20)])
    rise = np.abs(angle_rad - rest)
    return rise / max(float(rise.max()), 1e-9)  # within 0..1 already (np.clip's values: a no-op)


def _gap_after(path: GraspPath) -> np.ndarray:
    """path.gap_after: no step longer than MIN_GAP_S is a gap (`gap_mask`), known without its median."""
    t = path.t_s
    if path.gaps is None and t.size > 1 and (t[1:] - t[:-1]).max() <= MIN_GAP_S:
        return np.zeros(t.size - 1, dtype=bool)
    return path.gap_after


@dataclass(frozen=True)
class _ElbowPoints:
    """What an elbow circle is fitted to: points, the grasp normal at each, the arc they came from."""

    points: np.ndarray  # (M, 2) mm
    normal_of: np.ndarray  # (M, 2) the grasp normal n_i at each point's sample (eq. 21 moves it by -n_i)
    arc: ElbowArc | None  # HT's resampled arc; None for LS, which fits every sample


class _Circles(abc.ABC):
    """How one of the paper's models fits its two circles; `_identify` chains them (eqs. 20/28)."""

    method: str
    grid_var_mm2: float  # the accumulator grid's quantisation variance, per coordinate
    rho_mm: float | None  # the largest radius searched, if any

    @abc.abstractmethod
    def grasp(self, xz_mm: np.ndarray, normal: np.ndarray) -> Circle: ...

    @abc.abstractmethod
    def grasp_band_mm(self) -> float | None: ...

    @abc.abstractmethod
    def elbow_points(self, work: GraspPath, elbow: np.ndarray, normal: np.ndarray) -> _ElbowPoints: ...

    @abc.abstractmethod
    def elbow(self, pts: _ElbowPoints) -> Circle | str | None:
        """The elbow circle, or why there is none (a reason, or None: too few points)."""


class _HoughCircles(_Circles):
    """Upsilon_HT: Algorithm 1 on the grasp path, then on the time-aware elbow arc, refined by a kernel."""

    method = "ht"

    def __init__(self, bin_mm: float) -> None:
        self.bin_mm = bin_mm
        self.grid_var_mm2 = bin_mm**2 / 12.0
        self.rho_mm = RHO_MM

    def grasp(self, xz_mm: np.ndarray, normal: np.ndarray) -> Circle:
        return hough_circle(xz_mm, normal, bin_mm=self.bin_mm)

    def grasp_band_mm(self) -> float | None:
        return SUPPORT_BAND_MM

    def elbow_points(self, work: GraspPath, elbow: np.ndarray, normal: np.ndarray) -> _ElbowPoints:
        arc = elbow_arc(work.t_s, elbow, _gap_after(work))
        return _ElbowPoints(arc.points, normal[arc.index] if arc.index.size else np.zeros((0, 2)), arc)

    def elbow(self, pts: _ElbowPoints) -> Circle | str | None:
        arc = pts.arc
        if pts.points.shape[0] < MIN_ELBOW_ARC_POINTS or arc.has_normal.sum() < 3:
            return None
        coarse = hough_circle(pts.points[arc.has_normal], arc.normals[arc.has_normal], bin_mm=self.bin_mm)
        rms0 = circle_residuals(pts.points, coarse)[-1]
        kernel_min = self.bin_mm  # the votes' spread in r is at least the grid
        width = max(kernel_min, 2.0 * rms0) if math.isfinite(rms0) else kernel_min
        return hough_circle_kernel(pts.points, coarse, width, bin_mm=self.bin_mm)


class _LeastSquaresCircles(_Circles):
    """Upsilon_LS: eq. 27's circle on every sample of the grasp path, then of the elbow path."""

    method = "ls"
    grid_var_mm2 = 0.0
    rho_mm = None

    def grasp(self, xz_mm: np.ndarray, normal: np.ndarray) -> Circle:
        return ls_circle(xz_mm)

    def grasp_band_mm(self) -> float | None:
        return None

    def elbow_points(self, work: GraspPath, elbow: np.ndarray, normal: np.ndarray) -> _ElbowPoints:
        return _ElbowPoints(elbow, normal, None)

    def elbow(self, pts: _ElbowPoints) -> Circle | str | None:
        if pts.points.shape[0] < MIN_ELBOW_ARC_POINTS:
            return None
        try:
            return ls_circle(pts.points)
        except DummyarmError as e:
            return str(e)


def _elbow_covariance(
    pts: _ElbowPoints,
    circle: Circle,
    fit: Residuals,
    angle_rad: np.ndarray,
    var_l2: float,
    slip_mm: float,
    grid_var: float,
) -> np.ndarray:
    """cov of (r, s, t) of the elbow circle: its own, plus l_h2's and the slip budget's, plus the grid's."""
    cov, jac = circle_covariance(pts.points, circle, residuals=fit)
    if not np.isfinite(cov).all():
        return cov
    # the grasp's slip along the forearm moves the elbow as l_h2 would, in proportion to the rise
    # (a consider term with the stated budget, as the fit's)
    g = _elbow_sensitivity(jac, fit[4], pts.normal_of, _rise_progress(angle_rad))
    cov = cov + g[:, 0, None] * g[None, :, 0] * var_l2  # np.outer's values, without its wrapper
    cov = cov + g[:, 1, None] * g[None, :, 1] * (slip_mm / Z95) ** 2
    return cov + np.eye(3) * grid_var if grid_var else cov


def _elbow_blockers(l1_mm: float, arc_deg: float) -> list[str]:
    out = []
    if arc_deg < MIN_ELBOW_ARC_DEG:
        out.append(f"the elbow moved along an arc of only {arc_deg:.1f} deg; lift the elbow further")
    if not L1_PLAUSIBLE_MM[0] <= l1_mm <= L1_PLAUSIBLE_MM[1]:
        # a tiny circle through the resting elbow's cluster fits it well and means nothing
        out.append(
            f"l_h1 = {l1_mm:.0f} mm is no humerus ({L1_PLAUSIBLE_MM[0]:.0f}-{L1_PLAUSIBLE_MM[1]:.0f} mm): "
            "the elbow path is not one circle about a shoulder"
        )
    return out


def _identify(path: GraspPath, circles: _Circles, tolerance_mm: float, grasp_slip_mm: float) -> PlanarResult:
    """Eqs. 20/28: l_h2 from the grasp circle, the elbow path by eq. 21, l_h1 and the shoulder from its."""
    method = circles.method
    grasp_slip_mm = check_grasp_slip(grasp_slip_mm)
    check_grasp_arc(path)
    work = reduce_path(path)
    xz, normal = work.xz_mm, work.normal  # once: every step below reads them
    grasp_circle = circles.grasp(xz, normal)
    l2 = grasp_circle.r_mm
    cov2, _ = circle_covariance(xz, grasp_circle, circles.grasp_band_mm())
    var_l2 = float(cov2[0, 0]) + circles.grid_var_mm2
    l2_hw = Z95 * math.sqrt(var_l2) if var_l2 >= 0.0 else math.nan  # np.sqrt's NaN below 0
    elbow = xz - l2 * normal  # eq. 21
    pts = circles.elbow_points(work, elbow, normal)
    l1 = sx = sz = float("nan")
    l1_hw = sh_hw = float("inf")
    arc_deg = 0.0
    ci = {"l2": (l2 - l2_hw, l2 + l2_hw)}
    elbow_circle = circles.elbow(pts)
    blockers = [elbow_circle] if isinstance(elbow_circle, str) else []
    if isinstance(elbow_circle, Circle):
        fit = circle_residuals(pts.points, elbow_circle)
        ang = unwrap(np.arctan2(fit[1], fit[0]))  # each elbow point seen from the shoulder
        arc_deg = extent(ang) * DEG_PER_RAD
        l1, sx, sz = elbow_circle.r_mm, elbow_circle.s_mm, elbow_circle.t_mm
        cov1 = _elbow_covariance(pts, elbow_circle, fit, ang, var_l2, grasp_slip_mm, circles.grid_var_mm2)
        sd = np.sqrt(np.diagonal(cov1)).tolist()
        l1_hw = Z95 * sd[0]
        sh_hw = shoulder_radius_mm(cov1[1:, 1:])
        for k, (name, c) in enumerate((("l1", l1), ("shoulder_x", sx), ("shoulder_z", sz))):
            hw = Z95 * sd[k]
            ci[name] = (c - hw, c + hw)
        blockers += _elbow_blockers(l1, arc_deg)
    elif not blockers:
        blockers.append(
            f"the elbow hardly left its rest ({pts.points.shape[0]} points 2 mm apart); "
            "lift the elbow further"
        )
    if not decide(method, "l_h2", l2_hw, tolerance_mm).determined:
        # eqs. 20/28 derive the elbow path from l_h2: nothing after it can be trusted
        blockers.append("l_h2, from which the elbow path is derived (eq. 21), is not determined")
    if not math.isfinite(l1) or (blockers and arc_deg < MIN_ELBOW_ARC_DEG):
        l1 = sx = sz = float("nan")
        ci = {"l2": ci["l2"]}
    notes = []
    if pts.arc is not None and pts.arc.segments > 1:
        notes.append(
            f"the elbow path was split into {pts.arc.segments} pieces at time gaps (not interpolated)"
        )
    notes.extend(path_warnings(path))
    if math.isfinite(sx) and work is path:  # eq. 29 on the elbow path of eq. 21 already computed
        q1 = np.arctan2(elbow[:, 1] - sz, elbow[:, 0] - sx)
        pose = (elbow, q1, wrap_rad(path.psi_rad - q1))
    elif math.isfinite(sx):
        pose = joint_angles(path.xz_mm, path.psi_rad, l2, np.array([sx, sz]))
    else:
        nan = np.full(len(path), np.nan)
        pose = (elbow_from_grasp(path.xz_mm, path.psi_rad, l2), nan, nan)
    if circles.rho_mm is not None and max(l1 if math.isfinite(l1) else 0.0, l2) >= circles.rho_mm:
        notes.append(f"a radius reached rho = {RHO_MM} mm: the circle may be larger than the search")
    return build_result(
        method,
        PlanarArm(l1, l2, sx, sz),
        pose,
        0.0,  # `timed` sets the whole call's
        ci,
        (l1_hw, l2_hw, sh_hw),
        {"l1": blockers, "shoulder": blockers},
        tolerance_mm,
        notes,
        {
            "elbow_arc_deg": arc_deg,
            "grasp_support": grasp_circle.support,
            "l1_halfwidth_mm": l1_hw,
            "l2_halfwidth_mm": l2_hw,
            "shoulder_radius_mm": sh_hw,
            "grasp_slip_mm": grasp_slip_mm,
        },
    )


@timed
def estimate_ht(
    path: GraspPath,
    *,
    tolerance_mm: float = DEFAULT_TOLERANCE_MM,
    grasp_slip_mm: float = DEFAULT_GRASP_SLIP_MM,
    bin_mm: float = HOUGH_BIN_MM,
) -> PlanarResult:
    """Upsilon_HT, eq. 20: l_h2 = H(grasp path), l_h1 = H(elbow path by eq. 21), shoulder = F (eq. 19).

    H is Algorithm 1 (`circle.hough_circle`) on a grid of `bin_mm` (eq. 16; the paper's 1 mm): the
    grasp path votes along psi. Deviations on the
    elbow path, each documented in docs/method.md ("Ambiguities"): the path is made time-aware
    and resampled by length (`elbow_arc`), its normals come from symmetric chords, Algorithm 1's
    winner is refined by eq. 13 voted without normals with each vote spread in r
    (`kernel.hough_circle_kernel`), and the shoulder is the winning circle's centre. The plain
    Algorithm 1 is kept in tests/support/reference_ht.py. Flags and intervals: `flags`; the
    intervals allow for a grasp slip of `grasp_slip_mm` along the forearm (faults.py).
    """
    return _identify(path, _HoughCircles(bin_mm), tolerance_mm, grasp_slip_mm)


@timed
def estimate_ls(
    path: GraspPath,
    *,
    tolerance_mm: float = DEFAULT_TOLERANCE_MM,
    grasp_slip_mm: float = DEFAULT_GRASP_SLIP_MM,
) -> PlanarResult:
    """Upsilon_LS, eq. 28: l_h2 = LS(grasp path), l_h1 = LS(elbow path), shoulder = F (eq. 19).

    LS is the algebraic circle fit of eqs. 22-27 (`circle.ls_circle`) over every sample, as in
    the paper: the lifting phase is not on the forearm's circle, which biases l_h2 (Table 1),
    and eq. 21 carries that error into the elbow path (docs/reproduction.md measures how much).
    The shoulder is the centre of eq. 27's elbow circle.
    """
    return _identify(path, _LeastSquaresCircles(), tolerance_mm, grasp_slip_mm)
