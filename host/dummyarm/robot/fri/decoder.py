"""FRIMonitoringMessage -> RobotSample: the pose decoder shared by the live FRI client and replay.

The TCP pose comes from the measured joints through the LBR iiwa 7 kinematics, which every FRI
version sends; measuredCartesianPose is used only on request (docs/sources.md, FRI).
"""

from __future__ import annotations

import math
from collections import Counter
from typing import Any

import numpy as np

from dummyarm.robot.fri import fri_pb2
from dummyarm.robot.fri.messages import LBR_MONITORING_MESSAGE_ID, FriRejected, decode
from dummyarm.robot.kinematics import JOINT_LIMITS_RAD, N_JOINTS, TcpTransform
from dummyarm.robot.pose import sample_from_joints
from dummyarm.robot.stream import PoseDecoder, RobotSample

# Joints beyond the mechanical limits by more than this are a corrupted message, not a pose.
_LIMIT_MARGIN_RAD = 0.05
_LIMITS_RAD = (JOINT_LIMITS_RAD + _LIMIT_MARGIN_RAD).tolist()


def _joint_values(values: Any) -> np.ndarray | None:
    """Seven finite torques, or None (a message without them, or a damaged one)."""
    v = list(values)
    return np.array(v) if len(v) == N_JOINTS and all(map(math.isfinite, v)) else None


class FriPoseDecoder(PoseDecoder):
    """FRIMonitoringMessage → RobotSample, shared by the live client and replay."""

    def __init__(
        self,
        tcp: TcpTransform | None = None,
        use_measured_cartesian_pose: bool = False,
        measured_pose_position_scale: float = 0.001,
    ) -> None:
        self.tcp = tcp or TcpTransform()
        self.use_measured_cartesian_pose = use_measured_cartesian_pose
        # measuredCartesianPose element order x, y, z, qw, qx, qy, qz assumed; position unit
        # taken as mm (scale 0.001) — neither is verified (docs/sources.md, FRI), hence off by default.
        self.measured_pose_position_scale = measured_pose_position_scale
        self.stats: Counter[str] = Counter()

    def describe(self) -> dict[str, Any]:
        return {
            "kind": "fri",
            "tcp_offset_m": list(self.tcp.offset_m),
            "tcp_quaternion_wxyz": list(self.tcp.quaternion_wxyz),
            "use_measured_cartesian_pose": bool(self.use_measured_cartesian_pose),
        }

    def sample(self, msg: fri_pb2.FRIMonitoringMessage, t_host_ns: int) -> RobotSample | None:
        """The TCP pose in `msg`, or None (counted) when it carries no usable joint positions."""
        data = msg.monitorData
        # checked on Python floats: numpy's calls cost more than their work on 7 values, per message
        values = list(data.measuredJointPosition.value)
        if len(values) != N_JOINTS or not all(map(math.isfinite, values)):
            self.stats["no_joints"] += 1
            return None
        if any(abs(v) > limit for v, limit in zip(values, _LIMITS_RAD, strict=True)):
            self.stats["implausible_joints"] += 1
            return None
        if data.HasField("timestamp"):
            t_robot_ns = data.timestamp.sec * 1_000_000_000 + data.timestamp.nanosec
        else:
            self.stats["no_timestamp"] += 1
            t_robot_ns = t_host_ns
        joints = np.array(values)
        # The capture's timeline judges each datagram by its counter and timestamp together.
        sample = sample_from_joints(
            joints,
            t_robot_ns,
            t_host_ns,
            self.tcp,
            sequence=msg.header.sequenceCounter,
            measured_torque_nm=_joint_values(data.measuredTorque.value),
            external_torque_nm=_joint_values(data.externalTorque.value),
        )
        if self.use_measured_cartesian_pose and data.HasField("measuredCartesianPose"):
            element = np.array(data.measuredCartesianPose.element, dtype=float)
            norm = np.linalg.norm(element[3:]) if element.shape == (7,) else 0.0
            if np.all(np.isfinite(element)) and norm > 1e-9:
                sample = RobotSample(
                    t_robot_ns=t_robot_ns,
                    t_host_ns=t_host_ns,
                    position_m=element[:3] * self.measured_pose_position_scale,
                    quaternion_wxyz=element[3:] / norm,
                    joints_rad=joints,
                    sequence=msg.header.sequenceCounter,
                    measured_torque_nm=sample.measured_torque_nm,
                    external_torque_nm=sample.external_torque_nm,
                )
        self.stats["samples"] += 1
        return sample

    def decode(self, data: bytes, t_host_ns: int) -> RobotSample | None:
        """Decode one recorded datagram (replay); rejected ones are counted and give None."""
        try:
            msg = decode(data, fri_pb2.FRIMonitoringMessage, LBR_MONITORING_MESSAGE_ID)
        except FriRejected as e:
            self.stats[f"rejected_{e.kind}"] += 1
            return None
        return self.sample(msg, t_host_ns)
