"""The topics a lab plots and draws beside the record: robot joints, wrench, tf, the description,
and what the process driving the robot (`identify`) reports.

- `/robot_description` (std_msgs/String, latched): the bench's URDF (`dummyarm.capture.urdf`),
  once at the start.
- `/tf_static` (latched): every fixed transform known so far, resent whole each time one is added
  (as tf2's static broadcaster does): the flange and TCP, the dummy's ring and finger tips, S in
  the robot base at the grasp, and the dummy's base in S (placed so that its ring, at the angles of
  its first sample at or after the grasp, lies at the grasp point: S's origin).
- `/tf`: the LBR's seven joints from each measured pose, at most every `ROBOT_TF_PERIOD_NS` of
  device time (the joint states themselves are at the full rate); the dummy's six at every sample.
- `/robot/joint_states`: the measured joints (rad) and torques (effort, Nm), every FRI message.
- `/robot/grasp_wrench` (frame `tcp`): the wrench the TCP feels, from FRI's external joint torques
  τ_ext = Jᵀ w solved for w = (force, torque about the TCP) by least squares (the geometric
  Jacobian at the TCP, `dummyarm.robot.kinematics.jacobian`), expressed in the TCP's axes.
- Annotations queued by the driving process (`CaptureConfig.inbox`): `/robot/joint_command`,
  `/identify/estimate`, `/identify/events`, stamped with the host receive time of the robot sample
  they answer.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from dummyarm.capture import urdf
from dummyarm.capture.decoders import describe_robot
from dummyarm.capture.skeleton import skeleton_mm
from dummyarm.params import HardwareParams
from dummyarm.robot import kinematics
from dummyarm.robot.stream import RobotSample, RobotStream
from dummyarm.session import msgs
from dummyarm.session.mcapfile import McapSessionWriter

ROBOT_TF_PERIOD_NS = 10_000_000  # 100 Hz of /tf for the robot: what a 3D view can draw


@dataclass(frozen=True, slots=True)
class JointCommand:
    """The joints the driving process commanded in answer to the robot sample received at t_host_ns."""

    t_host_ns: int
    joints_rad: tuple[float, ...]


@dataclass(frozen=True, slots=True)
class EstimateUpdate:
    """The online estimate after the robot sample received at t_host_ns (mm, deg; NaN: none)."""

    t_host_ns: int
    values: dict[str, float | bool]  # the fields of msgs.ARM_ESTIMATE after its header


@dataclass(frozen=True, slots=True)
class Event:
    """Something the driving process wants on the record: a phase, the stop and its reason."""

    t_host_ns: int
    text: str
    level: int = msgs.LOG_INFO


Annotation = JointCommand | EstimateUpdate | Event


def _rotation_matrix(quaternion_wxyz: np.ndarray) -> np.ndarray:
    """The rotation (3, 3) of a quaternion w, x, y, z (normalised here, as scipy's Rotation does)."""
    w, x, y, z = (quaternion_wxyz / np.linalg.norm(quaternion_wxyz)).tolist()
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def robot_model_of(robot: RobotStream | None) -> tuple[str | None, kinematics.TcpTransform | None]:
    """The robot's model for the session's URDF: the LBR iiwa 7 behind FRI, else its TCP pose alone."""
    if robot is None:
        return None, None
    tcp = getattr(robot.decoder, "tcp", None)
    if describe_robot(robot).get("kind") == "fri" and isinstance(tcp, kinematics.TcpTransform):
        return "lbr_iiwa7", tcp
    return "pose", None


class LabTopics:
    """Writes the topics above into the session's MCAP writer (host ns in, UNIX epoch stamps out)."""

    def __init__(
        self,
        mcap: McapSessionWriter,
        params: HardwareParams,
        has_dummy: bool,
        robot_model: str | None,
        tcp: kinematics.TcpTransform | None,
    ) -> None:
        self.mcap, self.params, self.has_dummy = mcap, params, has_dummy
        self.robot_model, self.tcp = robot_model, tcp
        self.offset_ns = mcap.host_to_unix_ns
        self._static: dict[str, dict] = {}
        self._static_host_ns = 0
        self._last_robot_tf_ns: int | None = None
        self._placed = False
        self._frame_set = False
        self._last_angles: np.ndarray | None = None

    def start(self, t_host_ns: int) -> None:
        """The description and the fixed links, at the session's start."""
        unix = t_host_ns + self.offset_ns
        tcp = self.tcp or kinematics.TcpTransform()
        text = urdf.bench_urdf(
            self.params if self.has_dummy else None, self.robot_model, tcp.offset_m, tcp.quaternion_wxyz
        )
        self.mcap.write(msgs.DESCRIPTION_TOPIC, msgs.STRING[0], {"data": text}, t_host_ns)
        static = []
        if self.robot_model == "lbr_iiwa7":
            static += urdf.robot_static_transforms(unix, tcp.offset_m, tcp.quaternion_wxyz)
        if self.has_dummy:
            static += urdf.dummy_static_transforms(unix, self.params)
        self._add_static(static, t_host_ns)

    def _add_static(self, transforms: list[dict], t_host_ns: int) -> None:
        for tf in transforms:
            self._static[tf["child_frame_id"]] = tf
        # Each message holds every fixed frame so far, so it must not sort before the last one:
        # the dummy's placement can come from a sample received before the grasp pose was.
        self._static_host_ns = max(t_host_ns, self._static_host_ns)
        if self._static:
            message = {"transforms": list(self._static.values())}
            self.mcap.write(msgs.TF_STATIC_TOPIC, msgs.TF_MESSAGE[0], message, self._static_host_ns)

    def sagittal(self, t_ns: int, t_recv_ns: int, origin_m: Any, quat_wxyz: Any) -> None:
        tf = msgs.transform(t_ns + self.offset_ns, msgs.BASE_FRAME, msgs.SAGITTAL_FRAME, origin_m, quat_wxyz)
        self._frame_set = True
        self._add_static([tf], t_recv_ns)
        self._place_dummy(t_ns, t_recv_ns)

    def _place_dummy(self, t_ns: int, t_recv_ns: int) -> None:
        if self._placed or not self._frame_set or self._last_angles is None:
            return
        ring_mm = skeleton_mm(self.params, self._last_angles)[0, 2]
        tf = msgs.transform(
            t_ns + self.offset_ns, msgs.SAGITTAL_FRAME, urdf.DUMMY_BASE, -ring_mm * 1e-3, (1, 0, 0, 0)
        )
        self._placed = True
        self._add_static([tf], t_recv_ns)

    def dummy(self, t_ns: int, t_recv_ns: int, names: list[str], angles_rad: np.ndarray) -> None:
        self._last_angles = angles_rad
        by_name = {n: float(a) for n, a in zip(names, angles_rad, strict=True)}
        message = {"transforms": urdf.dummy_transforms(t_ns + self.offset_ns, self.params, by_name)}
        self.mcap.write(msgs.TF_TOPIC, msgs.TF_MESSAGE[0], message, t_recv_ns)
        self._place_dummy(t_ns, t_recv_ns)

    def robot(self, t_ns: int, s: RobotSample) -> None:
        if s.joints_rad is None or self.robot_model != "lbr_iiwa7":
            if self.robot_model is not None:  # a pose-only arm: its TCP on /tf
                tf = msgs.transform(
                    t_ns + self.offset_ns, msgs.BASE_FRAME, msgs.TCP_FRAME, s.position_m, s.quaternion_wxyz
                )
                self._robot_tf(t_ns, s.t_host_ns, [tf])
            return
        unix = t_ns + self.offset_ns
        effort = None if s.measured_torque_nm is None else s.measured_torque_nm.tolist()
        message = msgs.joint_state(unix, list(urdf.ROBOT_JOINT_NAMES), s.joints_rad.tolist(), effort)
        self.mcap.write(msgs.ROBOT_JOINTS_TOPIC, msgs.JOINT_STATE[0], message, s.t_host_ns)
        if s.external_torque_nm is not None:
            force, torque = self.wrench_at_tcp(s)
            message = msgs.wrench_stamped(unix, msgs.TCP_FRAME, force, torque)
            self.mcap.write(msgs.WRENCH_TOPIC, msgs.WRENCH_STAMPED[0], message, s.t_host_ns)
        self._robot_tf(t_ns, s.t_host_ns, None, s.joints_rad)

    def _robot_tf(self, t_ns: int, t_recv_ns: int, tfs: list[dict] | None, joints: Any = None) -> None:
        if self._last_robot_tf_ns is not None and t_ns - self._last_robot_tf_ns < ROBOT_TF_PERIOD_NS:
            return
        self._last_robot_tf_ns = t_ns
        message = {
            "transforms": tfs if tfs is not None else urdf.robot_transforms(t_ns + self.offset_ns, joints)
        }
        self.mcap.write(msgs.TF_TOPIC, msgs.TF_MESSAGE[0], message, t_recv_ns)

    def wrench_at_tcp(self, s: RobotSample) -> tuple[np.ndarray, np.ndarray]:
        """(force N, torque about the TCP Nm) in the TCP's axes from the external joint torques."""
        jac = kinematics.jacobian(s.joints_rad, self.tcp)
        w = np.linalg.lstsq(jac.T, s.external_torque_nm, rcond=None)[0]
        # in the TCP's axes: vᵀR = (Rᵀv)ᵀ for the force and the torque at once (scipy's Rotation
        # costs tens of microseconds a call, and this runs for every FRI message)
        in_tcp = w.reshape(2, 3) @ _rotation_matrix(s.quaternion_wxyz)
        return in_tcp[0], in_tcp[1]

    def annotate(self, a: Annotation) -> None:
        unix = a.t_host_ns + self.offset_ns
        match a:
            case JointCommand():
                message = msgs.joint_state(unix, list(urdf.ROBOT_JOINT_NAMES), list(a.joints_rad))
                self.mcap.write(msgs.COMMAND_TOPIC, msgs.JOINT_STATE[0], message, a.t_host_ns)
            case EstimateUpdate():
                message = {"header": {"stamp": msgs.stamp(unix), "frame_id": msgs.SAGITTAL_FRAME}, **a.values}
                self.mcap.write(msgs.ESTIMATE_TOPIC, msgs.ARM_ESTIMATE[0], message, a.t_host_ns)
            case Event():
                message = msgs.log(unix, a.level, "identify", a.text)
                self.mcap.write(msgs.EVENTS_TOPIC, msgs.LOG[0], message, a.t_host_ns)
