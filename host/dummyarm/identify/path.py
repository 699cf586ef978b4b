"""The identification line of eq. 3 as robot joint positions, and the speed it may be run at.

From the grasp pose x_G the line goes to x_R = x_G + l_h0 (cos q_hf + 1, sin q_hf + 1) in the
sagittal plane S while the forearm axis turns by +pi/2 (eq. 3). S is `dummyarm.arm.frame`'s: x̂
along the forearm from the elbow towards the hand, ẑ up. The paper's x in eq. 3 grows towards
the elbow (lifting the forearm about its resting elbow brings the grasp back over the elbow), so
in S the line runs along -x̂ and +ẑ; the turn is about x̂ × ẑ, which tilts the forearm axis from
x̂ towards ẑ. The twin plans the same line for its own scripted lift.

The line is sampled on a grid of path parameter s in [0, 1], each pose solved by `ik`. The
speed limit (2.5 % of each joint's maximum speed, the paper's) bounds ds/dt along the whole line:
ds/dt <= min over s and joints of v_j / |dq_j/ds|.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from dummyarm.arm.frame import DEFAULT_FOREARM_AXIS, SagittalFrame, frame_at_grasp
from dummyarm.identify import ik
from dummyarm.robot import kinematics
from dummyarm.robot.kinematics import TcpTransform
from dummyarm.robot.lbr_application import L_H0_M, MAX_SPEED_RAD_S, Q_HF_RAD, SPEED_FRACTION, x_r_offset_m
from scipy.spatial.transform import Rotation

GRID_POINTS = 401  # 1.8 mm and 0.23 deg of line between grid poses; joints are interpolated between


@dataclass(frozen=True)
class LiftPath:
    """The commanded line on a grid of s: joint positions, TCP positions, and the admissible rate."""

    frame: SagittalFrame  # S at the commanded grasp pose
    s: np.ndarray  # (M,) 0..1
    joints_rad: np.ndarray  # (M, 7)
    tcp_m: np.ndarray  # (M, 3) base frame
    turn_rad: float  # the forearm's turn over the whole line (eq. 3: pi/2)
    offset_s_mm: tuple[float, float]  # x_R - x_G in S (x, z)
    speed_limit_rad_s: np.ndarray  # (7,) per joint
    max_rate_per_s: float  # fastest ds/dt within every joint's limit along the line

    def joints_at(self, s: float) -> np.ndarray:
        """Joint positions at path parameter s (clamped to [0, 1]), linear between grid poses."""
        s = min(max(s, 0.0), 1.0)
        k = min(int(s * (len(self.s) - 1)), len(self.s) - 2)
        w = (s - self.s[k]) / (self.s[k + 1] - self.s[k])
        return (1.0 - w) * self.joints_rad[k] + w * self.joints_rad[k + 1]

    def lift_deg(self, s: float) -> float:
        """The forearm's commanded turn at s, deg (90 at x_R)."""
        return float(np.degrees(self.turn_rad * min(max(s, 0.0), 1.0)))

    def line_duration_s(self, ramp_s: float) -> float:
        """Time the whole line takes at the limit rate, with its start and end ramps."""
        return 1.0 / self.max_rate_per_s + ramp_s


def line_poses(
    start_pose: np.ndarray,
    frame: SagittalFrame,
    s: np.ndarray,
    l_h0_m: float = L_H0_M,
    q_hf_rad: float = Q_HF_RAD,
) -> np.ndarray:
    """Poses (M, 4, 4) of eq. 3's line at each s, from the 4x4 grasp pose `start_pose`."""
    dx, dz, dpsi = x_r_offset_m(l_h0_m, q_hf_rad)
    delta = -dx * frame.x_hat + dz * frame.z_hat
    axis = np.cross(frame.x_hat, frame.z_hat)
    turns = Rotation.from_rotvec(np.outer(s * dpsi, axis)).as_matrix()
    poses = np.tile(np.eye(4), (len(s), 1, 1))
    poses[:, :3, :3] = turns @ start_pose[:3, :3]
    poses[:, :3, 3] = start_pose[:3, 3] + np.outer(s, delta)
    return poses


def plan(
    start_rad: np.ndarray,
    tcp: TcpTransform | None = None,
    forearm_axis: tuple[float, float, float] = DEFAULT_FOREARM_AXIS,
    speed_fraction: float = SPEED_FRACTION,
    grid_points: int = GRID_POINTS,
) -> LiftPath:
    """The eq. 3 line from the grasp at joints `start_rad`, as joint positions and a rate limit."""
    tcp = tcp or TcpTransform()
    start = kinematics.tcp_pose(np.asarray(start_rad, float), tcp)
    position, quat = kinematics.pose_to_position_quaternion(start)
    frame = frame_at_grasp(position, quat, forearm_axis)
    s = np.linspace(0.0, 1.0, grid_points)
    joints = ik.track(line_poses(start, frame, s), start_rad, tcp)
    limit = speed_fraction * np.asarray(MAX_SPEED_RAD_S)
    dq_ds = np.abs(np.gradient(joints, s, axis=0))
    rate = float(np.min(limit / np.maximum(dq_ds, 1e-12)))
    dx, dz, dpsi = x_r_offset_m()
    return LiftPath(
        frame=frame,
        s=s,
        joints_rad=joints,
        tcp_m=joints_tcp(joints, tcp),
        turn_rad=dpsi,
        offset_s_mm=(-dx * 1e3, dz * 1e3),
        speed_limit_rad_s=limit,
        max_rate_per_s=rate,
    )


def joints_tcp(joints_rad: np.ndarray, tcp: TcpTransform) -> np.ndarray:
    """TCP positions (N, 3) for joint rows (N, 7)."""
    return np.array([kinematics.tcp_pose(q, tcp)[:3, 3] for q in joints_rad])
