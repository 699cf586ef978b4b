"""The 3D variant: the joint fit on a sphere, for paths that leave the sagittal plane.

The paper's main limitation (Sec. V) is the plane S. In 3D the elbow, x_hG - l_h2 u with u the
gripper's measured forearm axis, lies on a sphere of radius l_h1 about the (fixed, spherical)
shoulder, whatever plane the lift is in. The same robust, bounded solver and intervals as `fit`
(joint.py) run with a 3D shoulder. When the elbow path is (nearly) planar, a circle lies on
infinitely many spheres: the shoulder's offset from that plane and l_h1 trade off
(l_h1^2 = r^2 + h^2), so the fit is made in the path's own plane (the shoulder assumed in it, as
the paper assumes for S) and l_h1 and the shoulder are marked undetermined, with the reason.
"""

from __future__ import annotations

import time

import numpy as np
from scipy import stats

from dummyarm.arm.path import GraspPath, GraspPath3D
from dummyarm.errors import DummyarmError
from dummyarm.estimate.faults import DEFAULT_GRASP_SLIP_MM, check_grasp_slip
from dummyarm.estimate.flags import DEFAULT_TOLERANCE_MM
from dummyarm.estimate.joint import MODEL_FLOOR_MM, _ci, fit_joint_model, fit_warnings
from dummyarm.estimate.model import SphereArm
from dummyarm.estimate.path import check_units
from dummyarm.estimate.result import SphereResult, build_result

COPLANAR_MM = 0.5  # the elbow path's rms spread out of its best plane below which it is planar


def _plane(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """(mean, rows = in-plane axes then normal, rms spread along the normal) of (N, 3) points."""
    mean = points.mean(axis=0)
    _, sv, vt = np.linalg.svd(points - mean, full_matrices=False)
    return mean, vt, float(sv[-1] / np.sqrt(points.shape[0]))


def as_3d(path: GraspPath) -> GraspPath3D:
    """A path in S as a 3D path (y = 0): fit3d on it finds the plane and says the lift is planar."""
    n = len(path)
    xyz = np.column_stack((path.x_mm, np.zeros(n), path.z_mm))
    axis = np.column_stack((np.cos(path.psi_rad), np.zeros(n), np.sin(path.psi_rad)))
    return GraspPath3D(path.t_s, xyz, axis, notes=path.notes)


def estimate_fit_3d(
    path: GraspPath3D | GraspPath,
    *,
    tolerance_mm: float = DEFAULT_TOLERANCE_MM,
    grasp_slip_mm: float = DEFAULT_GRASP_SLIP_MM,
) -> SphereResult:
    """l_h1, l_h2 and the 3D shoulder with 95 % intervals on all five; q_h1 elevation, q_h2 flexion.

    `grasp_slip_mm` is the slip along the forearm (mm) the intervals allow for (faults.py).
    """
    grasp_slip_mm = check_grasp_slip(grasp_slip_mm)
    check_units(path)
    if isinstance(path, GraspPath):
        path = as_3d(path)
    spread = np.ptp(path.forearm_axis, axis=0).max()
    if spread < np.deg2rad(5.0):
        raise DummyarmError("the path has no arc: the forearm axis turns by less than 5 deg")
    t0 = time.perf_counter()
    model = fit_joint_model(path.xyz_mm, path.forearm_axis, grasp_slip_mm=grasp_slip_mm)
    elbow = path.xyz_mm - model.theta[1] * path.forearm_axis
    mean, axes, off_plane = _plane(elbow[model.inliers])
    # a circle lies on a family of spheres: the 3D fit says so by an infinite or huge variance
    planar = off_plane < COPLANAR_MM or model.at_bound or not np.isfinite(model.cov).all()
    if planar:  # fit in the plane: 2D coordinates along its first two axes
        to2 = axes[:2]
        m2 = fit_joint_model(
            (path.xyz_mm - mean) @ to2.T, path.forearm_axis @ to2.T, grasp_slip_mm=grasp_slip_mm
        )
        theta = np.concatenate((m2.theta[:2], mean + m2.theta[2:] @ to2))
        jac = np.zeros((5, 4))  # (l1, l2, x, y, z) from (l1, l2, a, b)
        jac[0, 0] = jac[1, 1] = 1.0
        jac[2:, 2:] = to2.T
        cov = jac @ m2.cov @ jac.T
        model, sigma, inliers = m2, m2.sigma_mm, m2.inliers
    else:
        theta, cov, sigma, inliers = model.theta, model.cov, model.sigma_mm, model.inliers
    l1, l2 = float(theta[0]), float(theta[1])
    shoulder = theta[2:]
    elbow = path.xyz_mm - l2 * path.forearm_axis
    h = elbow - shoulder
    q1 = np.arctan2(h[:, 2], np.hypot(h[:, 0], h[:, 1]))
    hu = h / np.linalg.norm(h, axis=1)[:, None]
    q2 = np.arccos(np.clip(np.einsum("ij,ij->i", hu, path.forearm_axis), -1.0, 1.0))
    runtime = time.perf_counter() - t0
    dof = int(inliers.sum()) - (4 if planar else 5)
    cov = cov + np.diag(MODEL_FLOOR_MM) ** 2
    var = np.diag(cov)
    ci = [_ci(float(theta[k]), float(var[k]), dof) for k in range(5)]
    if planar:  # the shoulder's coordinates along the plane's normal are not identified at all
        for k in range(3):
            if abs(axes[2][k]) > 1e-6:
                ci[2 + k] = (-np.inf, np.inf)
    tq = float(stats.t.ppf(0.975, dof)) / 1.959964
    halves = [(c[1] - c[0]) / 2.0 for c in ci]
    ev = np.linalg.eigvalsh(cov[2:, 2:])
    sh_radius = float(np.sqrt(stats.chi2.ppf(0.95, 3) * max(float(ev.max()), 0.0))) * tq
    blockers = ["the fit ended on a bound of its search"] if model.at_bound else []
    plane_block = []
    if planar:
        plane_block = [
            f"the elbow path is planar (spread {off_plane:.2f} mm out of its plane): the shoulder's "
            "offset from that plane and l_h1 trade off; both are given for a shoulder in the plane"
        ]
    return build_result(
        "fit3d",
        SphereArm(l1, l2, *(float(v) for v in shoulder)),
        (elbow[:, [0, 2]], q1, q2),
        runtime,
        dict(zip(("l1", "l2", "shoulder_x", "shoulder_y", "shoulder_z"), ci, strict=True)),
        (halves[0], halves[1], sh_radius),
        {"l1": blockers + plane_block, "l2": blockers, "shoulder": blockers + plane_block},
        tolerance_mm,
        [*fit_warnings(model), *path.notes],
        {
            "residual_rms_mm": sigma,
            "outliers": float((~inliers).sum()),
            "off_plane_mm": off_plane,
            "l1_halfwidth_mm": halves[0],
            "l2_halfwidth_mm": halves[1],
            "shoulder_radius_mm": sh_radius,
        },
    )
