"""Turning a robot's measured joints into the TCP pose every robot stream delivers."""

from __future__ import annotations

import numpy as np

from dummyarm.robot import kinematics
from dummyarm.robot.kinematics import TcpTransform
from dummyarm.robot.stream import RobotSample


def sample_from_joints(
    joints_rad: np.ndarray,
    t_robot_ns: int,
    t_host_ns: int,
    tcp: TcpTransform,
    sequence: int | None = None,
    measured_torque_nm: np.ndarray | None = None,
    external_torque_nm: np.ndarray | None = None,
) -> RobotSample:
    """A RobotSample whose TCP pose is the LBR iiwa 7 forward kinematics of `joints_rad`."""
    position_m, quaternion_wxyz = kinematics.pose_to_position_quaternion(kinematics.tcp_pose(joints_rad, tcp))
    return RobotSample(
        t_robot_ns=t_robot_ns,
        t_host_ns=t_host_ns,
        position_m=position_m,
        quaternion_wxyz=quaternion_wxyz,
        joints_rad=np.array(joints_rad, dtype=float),
        sequence=sequence,
        measured_torque_nm=measured_torque_nm,
        external_torque_nm=external_torque_nm,
    )
