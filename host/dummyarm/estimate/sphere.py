"""The 3D variant: the joint fit on a sphere, for paths that leave the sagittal plane.

The paper's main limitation (Sec. V) is the plane S. In 3D the elbow, x_hG - l_h2 u with u the
gripper's measured forearm axis (eq. 21), lies on a sphere of radius l_h1 about the shoulder,
whatever plane the lift is in (eq. 30 on a sphere): a person's shoulder is taken as a ball; the
dummy's is its own chain of offset axes, whose motion of the shoulder's point is taken out of the
path first (dummy_chain.py), leaving the sphere about that point as the path starts. The same
robust, bounded solver and intervals as `fit`
(joint.py) run with a 3D shoulder. When the elbow path is (nearly) planar, a circle lies on
infinitely many spheres: the shoulder's offset from that plane and l_h1 trade off
(l_h1^2 = r^2 + h^2), so the fit is made in the path's own plane (the shoulder assumed in it, as
the paper assumes for S) and l_h1 and the shoulder are marked undetermined, with the reason.
"""

from __future__ import annotations

import time

import numpy as np

from dummyarm.arm.path import GraspPath, GraspPath3D
from dummyarm.errors import DummyarmError
from dummyarm.estimate.arm_choice import choose_arm
from dummyarm.estimate.dummy_chain import ShoulderChain, anchor_allowance_mm, displacement_mm, dummy_chain
from dummyarm.estimate.faults import DEFAULT_GRASP_SLIP_MM, check_grasp_slip
from dummyarm.estimate.flags import DEFAULT_TOLERANCE_MM
from dummyarm.estimate.joint import MODEL_FLOOR_MM, JointModel, _ci, fit_joint_model, fit_warnings
from dummyarm.estimate.model import SphereArm
from dummyarm.estimate.path import check_units
from dummyarm.estimate.quantiles import chi2_95, t975
from dummyarm.estimate.result import SphereResult, build_result
from dummyarm.estimate.shoulder_motion import (
    check_shoulder_motion,
    dummy_axes_motion_mm,
    widen,
    widen_shoulder,
)
from dummyarm.estimate.sphere_checks import noise_mm

# The elbow path is planar when its rms spread out of its best plane is within this many times its
# own measured noise (second differences, sphere_checks.noise_mm), and at least COPLANAR_FLOOR_MM
# (a noiseless path: the twin's grasp compliance leaves ~0.1 mm); a fixed 0.5 mm sat at the noise.
COPLANAR_NOISE = 1.5
COPLANAR_FLOOR_MM = 0.3
SUBJECTS_3D = ("dummy", "person")
CHAIN_PASSES = 8  # of d given the arm, then the arm given d (dummy_chain.py); 2-4 reach 0.01 mm
CHAIN_CONVERGED_MM = 0.01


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


def _planar(
    xyz: np.ndarray, axis: np.ndarray, model: JointModel
) -> tuple[bool, np.ndarray, np.ndarray, float, float]:
    """(whether the elbow path of `model`'s l_h2 is planar, its plane's mean and axes, its spread out
    of that plane and the spread below which it is planar, mm)."""
    elbow = xyz - model.theta[1] * axis
    mean, axes, off_plane = _plane(elbow[model.inliers])
    coplanar = max(COPLANAR_FLOOR_MM, COPLANAR_NOISE * noise_mm(elbow[model.inliers]))
    # a circle lies on a family of spheres: the 3D fit says so by an infinite or huge variance
    planar = off_plane < coplanar or model.at_bound or not np.isfinite(model.cov).all()
    return bool(planar), mean, axes, off_plane, coplanar


def _follow_chain(
    chain: ShoulderChain,
    xyz: np.ndarray,
    axis: np.ndarray,
    model: JointModel,
    slip_mm: float,
) -> tuple[np.ndarray, JointModel, np.ndarray]:
    """(the path with the chain's motion of the shoulder point taken out, the arm fitted to it, that
    motion d (N, 3) mm), alternating d given the arm and the arm given d from the ball's arm."""
    for _ in range(CHAIN_PASSES):
        moved = displacement_mm(chain, xyz, axis, model.theta)
        new = fit_joint_model(xyz - moved, axis, x0=model.theta, warm_only=True, grasp_slip_mm=slip_mm)
        step = float(np.max(np.abs(new.theta - model.theta)))
        model = new
        if step < CHAIN_CONVERGED_MM:
            break
    moved = displacement_mm(chain, xyz, axis, model.theta)
    return xyz - moved, model, moved


def estimate_fit_3d(
    path: GraspPath3D | GraspPath,
    *,
    tolerance_mm: float = DEFAULT_TOLERANCE_MM,
    grasp_slip_mm: float = DEFAULT_GRASP_SLIP_MM,
    shoulder_motion_mm: float = 0.0,
    subject: str = "dummy",
    chain: ShoulderChain | None = None,
) -> SphereResult:
    """l_h1, l_h2 and the 3D shoulder with 95 % intervals on all five; q_h1 elevation, q_h2 flexion.

    `grasp_slip_mm` is the slip along the forearm (mm) the intervals allow for (faults.py);
    `shoulder_motion_mm` how far the shoulder may move over the lift (shoulder_motion.py).
    `subject` "dummy" fits the dummy's own shoulder chain (dummy_chain.py: the shoulder's point
    moves with abduction and rotation as the CAD's axes move it; the shoulder reported is its
    point as the path starts; `chain` that chain, default the packaged parameter file's); "person" a
    ball joint, beside which what offset axes like the
    dummy's would move it by the elbow's sideways turn is allowed for. Of several arms that fit
    (arm_choice.py), one whose elbow moves while the forearm turns about the resting elbow is ruled
    out, and a second within noise leaves the flags false.
    """
    if subject not in SUBJECTS_3D:
        raise DummyarmError(f"unknown subject {subject!r}; choose one of {', '.join(SUBJECTS_3D)}")
    grasp_slip_mm = check_grasp_slip(grasp_slip_mm)
    shoulder_motion_mm = check_shoulder_motion(shoulder_motion_mm)
    check_units(path)
    if isinstance(path, GraspPath):
        path = as_3d(path)
    spread = np.ptp(path.forearm_axis, axis=0).max()
    if spread < np.deg2rad(5.0):
        raise DummyarmError("the path has no arc: the forearm axis turns by less than 5 deg")
    t0 = time.perf_counter()
    raw, axis = path.xyz_mm, path.forearm_axis
    noise = noise_mm(raw)
    model = fit_joint_model(raw, axis, grasp_slip_mm=grasp_slip_mm)
    xyz, moved = raw, np.zeros_like(raw)
    # planar as measured: a plane of the elbow path the chain would leave were it to move at all
    if subject == "dummy" and not _planar(raw, axis, model)[0]:
        xyz, model, moved = _follow_chain(chain or dummy_chain(), raw, axis, model, grasp_slip_mm)
    # the resting elbow is the table's, wherever the chain has moved the shoulder
    choice = choose_arm(xyz, axis, model, noise, tolerance_mm, grasp_slip_mm, turn_xyz=raw)
    model = choice.model
    planar, mean, axes, off_plane, coplanar = _planar(raw, axis, model)
    if planar:  # fit in the plane: 2D coordinates along its first two axes
        xyz, moved = raw, np.zeros_like(raw)
        to2 = axes[:2]
        m2 = fit_joint_model((xyz - mean) @ to2.T, axis @ to2.T, grasp_slip_mm=grasp_slip_mm)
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
    elbow = xyz - l2 * axis  # less the chain's motion of the shoulder's point: h = E_i - F_i
    h = elbow - shoulder
    q1 = np.arctan2(h[:, 2], np.hypot(h[:, 0], h[:, 1]))
    hu = h / np.linalg.norm(h, axis=1)[:, None]
    q2 = np.arccos(np.clip(np.einsum("ij,ij->i", hu, path.forearm_axis), -1.0, 1.0))
    runtime = time.perf_counter() - t0
    dof = int(inliers.sum()) - (4 if planar else 5)
    cov = cov + np.diag(MODEL_FLOOR_MM) ** 2
    var = np.diag(cov)
    ci = [_ci(float(theta[k]), float(var[k]), dof) for k in range(5)]
    if planar:  # the shoulder's coordinates along the plane's normal are not identified at all,
        # and a shoulder off the plane makes the humerus longer: l_h1 = sqrt(r^2 + h^2) >= r
        for k in range(3):
            if abs(axes[2][k]) > 1e-6:
                ci[2 + k] = (-np.inf, np.inf)
        ci[0] = (ci[0][0], np.inf)
    tq = t975(dof) / 1.959964
    halves = [(c[1] - c[0]) / 2.0 for c in ci]
    ev = np.linalg.eigvalsh(cov[2:, 2:])
    sh_radius = float(np.sqrt(chi2_95(3) * max(float(ev.max()), 0.0))) * tq
    blockers = ["the fit ended on a bound of its search"] if model.at_bound else []
    plane_block = []
    rivals = [] if planar else choice.blockers  # in a plane the sphere's family is the rival
    if planar:
        plane_block = [
            f"the elbow path is planar (spread {off_plane:.2f} mm out of its plane): the shoulder's "
            "offset from that plane and l_h1 trade off; both are given for a shoulder in the plane"
        ]
    result = build_result(
        "fit3d",
        SphereArm(l1, l2, *(float(v) for v in shoulder)),
        (elbow[:, [0, 2]], q1, q2),
        runtime,
        dict(zip(("l1", "l2", "shoulder_x", "shoulder_y", "shoulder_z"), ci, strict=True)),
        (halves[0], halves[1], sh_radius),
        {
            "l1": blockers + rivals + plane_block,
            "l2": blockers + choice.l2_blockers,
            "shoulder": blockers + rivals + plane_block,
        },
        tolerance_mm,
        [*fit_warnings(model), *path.notes],
        {
            "residual_rms_mm": sigma,
            "outliers": float((~inliers).sum()),
            "off_plane_mm": off_plane,
            "off_plane_limit_mm": coplanar,
            "noise_mm": noise,
            "turn_l2_mm": choice.turn_l2_mm,
            "turn_elbow_sweep_mm": choice.turn_sweep_mm,
            "second_minimum_l2_mm": choice.rival_l2_mm,
            "l1_halfwidth_mm": halves[0],
            "l2_halfwidth_mm": halves[1],
            "shoulder_radius_mm": sh_radius,
            # where the chain was followed (a path off the plane): how far it moved the shoulder's point
            **({"shoulder_moved_mm": float(np.linalg.norm(moved, axis=1).max())} if moved.any() else {}),
        },
    )
    if moved.any():  # the chain was followed: its anchor, the joints at the path's start
        allowance, why = anchor_allowance_mm(chain or dummy_chain(), raw, axis, theta, sh_radius)
        result = widen_shoulder(result, allowance, why)
    if subject == "person":
        axes_mm = dummy_axes_motion_mm(elbow[inliers], shoulder)
        result = widen(result, elbow[inliers], axes_mm, "offset shoulder axes")
    return widen(result, elbow[inliers], shoulder_motion_mm)
