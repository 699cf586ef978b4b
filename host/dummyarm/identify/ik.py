"""LBR iiwa 7 inverse kinematics: damped least squares with a null-space posture term.

The identification line is a Cartesian path; FRI's joint overlay takes joint positions. Each pose
of the line is reached from the previous solution by Gauss-Newton steps on the 6-D pose error,
damped (Wampler's damped least squares, so a near-singular pose gives a small step instead of a
wild one) and with a posture term in the Jacobian's null space: the 7th degree of freedom (the
elbow's swivel) stays where the grasp put it, as the robot's own null-space stiffness keeps it.
Forward kinematics and the Jacobian are `dummyarm.robot.kinematics`'.
"""

from __future__ import annotations

import numpy as np
from dummyarm.errors import DummyarmError
from dummyarm.robot import kinematics
from dummyarm.robot.kinematics import JOINT_LIMITS_RAD, N_JOINTS, TcpTransform

DAMPING = 1e-3  # lambda of the damped least squares (m, rad): small next to any pose step here
NULL_GAIN = 0.5  # share of the posture error removed per iteration, in the null space
TOLERANCE_M = 1e-7  # position error at which a pose counts as reached (rotation in rad alike)
MAX_ITERATIONS = 50
JOINT_LIMIT_MARGIN_RAD = np.radians(3.0)  # solutions keep this far from the mechanical limits


def pose_error(current: np.ndarray, target: np.ndarray) -> np.ndarray:
    """(dp, dtheta) taking the 4x4 pose `current` to `target`, both in the base frame."""
    rot = kinematics.rotation_vector(target[:3, :3] @ current[:3, :3].T)
    return np.concatenate([target[:3, 3] - current[:3, 3], rot])


def solve(
    target: np.ndarray,
    seed_rad: np.ndarray,
    posture_rad: np.ndarray,
    tcp: TcpTransform | None = None,
    accept: float = TOLERANCE_M,
    iterations: int = MAX_ITERATIONS,
) -> np.ndarray:
    """Joint angles putting the TCP at the 4x4 `target`, from `seed_rad`, posture kept near `posture_rad`.

    `accept` (m and rad) is the error left that still counts as reached: a motion that solves a
    new target every cycle from the last solution takes a few iterations and leaves the rest to
    the next cycle. Raises DummyarmError when the pose is not reached within the joint limits.
    """
    tcp = tcp or TcpTransform()
    q = np.asarray(seed_rad, float).copy()
    posture = np.asarray(posture_rad, float)
    for _ in range(iterations):
        err = pose_error(kinematics.tcp_pose(q, tcp), target)
        if np.max(np.abs(err)) < TOLERANCE_M:
            break
        jac = kinematics.jacobian(q, tcp)
        jjt = jac @ jac.T + DAMPING**2 * np.eye(6)
        step = jac.T @ np.linalg.solve(jjt, err)
        # the posture pull, projected so it does not move the TCP: (I - J^+ J); the exact
        # pseudo-inverse here, since a damped one would leak the pull into the pose a little
        null = np.eye(N_JOINTS) - np.linalg.pinv(jac) @ jac
        q = q + step + NULL_GAIN * null @ (posture - q)
    else:
        err = pose_error(kinematics.tcp_pose(q, tcp), target)
    if np.max(np.abs(err)) >= max(accept, TOLERANCE_M):
        raise DummyarmError(
            f"the robot cannot reach the pose {np.round(target[:3, 3], 3).tolist()} m "
            f"(left {np.linalg.norm(err[:3]) * 1e3:.1f} mm off): the identification line leaves its workspace"
        )
    if np.any(np.abs(q) > JOINT_LIMITS_RAD - JOINT_LIMIT_MARGIN_RAD):
        joint = int(np.argmax(np.abs(q) - JOINT_LIMITS_RAD))
        raise DummyarmError(
            f"the identification line needs joint A{joint + 1} at {np.degrees(q[joint]):.0f} deg, within "
            f"{np.degrees(JOINT_LIMIT_MARGIN_RAD):.0f} deg of its limit: grasp with another robot posture"
        )
    return q


def track(targets: np.ndarray, start_rad: np.ndarray, tcp: TcpTransform | None = None) -> np.ndarray:
    """Joint angles (N, 7) for a sequence of 4x4 poses (N, 4, 4), each solved from the last.

    The posture kept is the start's, so the robot's swivel does not drift along the path.
    """
    q = np.asarray(start_rad, float)
    out = np.empty((len(targets), N_JOINTS))
    for i, target in enumerate(targets):
        q = solve(target, q, start_rad, tcp)
        out[i] = q
    return out
