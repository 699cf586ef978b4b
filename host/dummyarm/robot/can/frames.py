"""CAN pose profiles: which DBC frames make one pose, and the raw form capture records.

A profile names the DBC messages of one pose set, in the order the robot sends them, and turns
their decoded signals into a TCP pose. `CanPoseDecoder` groups frames into sets (below) and is
shared by the live `can` stream and replay.

Grouping: a set starts with its first frame and must continue in order; a frame out of order,
a repeated frame, or a set older than `max_set_span_s` drops the partial set (counted in
`partial_pose_sets`), and frames that arrive with no set started are counted in
`orphan_pose_frames` — frames of two sampling cycles are never mixed. A pose is emitted when the last
frame of a set arrives, stamped with that frame's receive time.
"""

from __future__ import annotations

import struct
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import cantools
import numpy as np
from scipy.spatial.transform import Rotation

from dummyarm.errors import DummyarmError
from dummyarm.robot.stream import PoseDecoder, RobotSample

# Package data, through importlib.resources: an installed package is a real directory (pip never
# installs zipped), and cantools and the session's meta.json want a file name.
DBC_DIR = Path(str(resources.files(__package__).joinpath("dbc")))

# Raw CAN frames are recorded as Linux SocketCAN `struct can_frame` (16 bytes, little-endian
# id word with the EFF/RTR/ERR flag bits), the layout candump and Wireshark already read.
_CAN_FRAME = struct.Struct("<IB3x8s")
CAN_EFF_FLAG = 0x80000000
CAN_RTR_FLAG = 0x40000000
CAN_ERR_FLAG = 0x20000000


def pack_can_frame(
    arbitration_id: int, data: bytes, extended: bool = False, remote: bool = False, error: bool = False
) -> bytes:
    word = arbitration_id & (0x1FFFFFFF if extended else 0x7FF)
    word |= (
        (CAN_EFF_FLAG if extended else 0) | (CAN_RTR_FLAG if remote else 0) | (CAN_ERR_FLAG if error else 0)
    )
    return _CAN_FRAME.pack(word, len(data), bytes(data[:8]))


def unpack_can_frame(raw: bytes) -> tuple[int, bytes, bool, bool, bool]:
    """(arbitration_id, data, extended, remote, error) of a recorded frame."""
    if len(raw) != _CAN_FRAME.size:
        raise DummyarmError(f"a recorded CAN frame is {_CAN_FRAME.size} bytes; got {len(raw)}")
    word, dlc, data = _CAN_FRAME.unpack(raw)
    extended = bool(word & CAN_EFF_FLAG)
    arbitration_id = word & (0x1FFFFFFF if extended else 0x7FF)
    return arbitration_id, data[: min(dlc, 8)], extended, bool(word & CAN_RTR_FLAG), bool(word & CAN_ERR_FLAG)


Pose = tuple[np.ndarray, np.ndarray, int | None]  # position_m, quaternion_wxyz, robot time µs


@dataclass(frozen=True)
class PoseProfile:
    """How one robot's DBC frames become a TCP pose."""

    dbc: Path
    pose_messages: tuple[str, ...]  # one pose set, in the order the robot sends it
    to_pose: Callable[[dict[str, float], str], Pose]
    joint_messages: tuple[str, ...] = ()
    joint_signals: tuple[str, ...] = ()  # deg


def _piper_pose(signals: dict[str, float], euler_seq: str) -> Pose:
    position_m = np.array([signals["X"], signals["Y"], signals["Z"]]) * 1e-3
    angles_deg = [signals["RX"], signals["RY"], signals["RZ"]]
    quat = Rotation.from_euler(euler_seq, angles_deg, degrees=True).as_quat(scalar_first=True)
    return position_m, quat if quat[0] >= 0 else -quat, None


def _generic_pose(signals: dict[str, float], euler_seq: str) -> Pose:
    position_m = np.array([signals["X"], signals["Y"], signals["Z"]]) * 1e-3
    quat = np.array([signals["QW"], signals["QX"], signals["QY"], signals["QZ"]])
    norm = np.linalg.norm(quat)
    if norm < 0.5:  # a zero quaternion is a bridge fault, not an orientation
        raise ValueError(f"quaternion norm {norm:.3f}")
    quat = quat / norm
    return position_m, quat if quat[0] >= 0 else -quat, int(signals["T_ROBOT"])


PROFILES: dict[str, PoseProfile] = {
    "piper": PoseProfile(
        dbc=DBC_DIR / "piper.dbc",
        pose_messages=("ARM_END_POSE_1", "ARM_END_POSE_2", "ARM_END_POSE_3"),
        to_pose=_piper_pose,
        joint_messages=("ARM_JOINT_FEEDBACK_12", "ARM_JOINT_FEEDBACK_34", "ARM_JOINT_FEEDBACK_56"),
        joint_signals=("J1", "J2", "J3", "J4", "J5", "J6"),
    ),
    "generic": PoseProfile(
        dbc=DBC_DIR / "generic_pose.dbc",
        pose_messages=("POSE_XY", "POSE_Z_TIME", "POSE_QUAT"),
        to_pose=_generic_pose,
    ),
}


class _FrameSet:
    """Frames of one set arriving in order; `add` returns the merged signals when complete."""

    def __init__(self, frame_ids: tuple[int, ...], max_span_ns: int, stats: Counter[str], name: str) -> None:
        self.frame_ids = frame_ids
        self.max_span_ns = max_span_ns
        self.stats = stats
        self.name = name
        self._signals: dict[str, float] = {}
        self._next = 0
        self._t0_ns = 0

    def add(self, index: int, signals: dict[str, float], t_ns: int) -> dict[str, float] | None:
        if self._next and (index != self._next or t_ns - self._t0_ns > self.max_span_ns):
            self.stats[f"partial_{self.name}_sets"] += 1
            self._next = 0
        if index != self._next:
            self.stats[f"orphan_{self.name}_frames"] += 1  # mid-set frame with no start
            return None
        if index == 0:
            self._signals = {}
            self._t0_ns = t_ns
        self._signals.update(signals)
        self._next = index + 1
        if self._next < len(self.frame_ids):
            return None
        self._next = 0
        return self._signals


class CanPoseDecoder(PoseDecoder):
    """CAN frames → RobotSample, by a profile's DBC; every frame is counted by what it was."""

    def __init__(
        self,
        profile: str = "piper",
        dbc: str | Path | None = None,
        euler_seq: str = "xyz",
        max_set_span_s: float = 0.05,
    ) -> None:
        self.profile_name = profile
        try:
            self.profile = PROFILES[profile]
        except KeyError:
            raise DummyarmError(
                f"unknown CAN pose profile {profile!r}; known: {', '.join(PROFILES)}"
            ) from None
        path = Path(dbc) if dbc is not None else self.profile.dbc
        self.dbc_path = path  # recorded by capture, so replay decodes with the same file
        try:
            self.db = cantools.database.load_file(str(path), strict=True)
        except (OSError, cantools.database.UnsupportedDatabaseFormatError) as e:
            raise DummyarmError(f"cannot read the DBC file {path}: {e}") from None
        try:
            pose_ids = tuple(self.db.get_message_by_name(n).frame_id for n in self.profile.pose_messages)
            joint_ids = tuple(self.db.get_message_by_name(n).frame_id for n in self.profile.joint_messages)
        except KeyError as e:
            raise DummyarmError(
                f"the DBC file {path} has no message {e} that profile {profile!r} needs"
            ) from None
        self.euler_seq = euler_seq
        self.stats: Counter[str] = Counter()
        span_ns = int(max_set_span_s * 1e9)
        self._pose_set = _FrameSet(pose_ids, span_ns, self.stats, "pose")
        self._joint_set = _FrameSet(joint_ids, span_ns, self.stats, "joint")
        self._role = {fid: (self._pose_set, i) for i, fid in enumerate(pose_ids)}
        self._role.update({fid: (self._joint_set, i) for i, fid in enumerate(joint_ids)})
        self._joints_rad: np.ndarray | None = None
        self._joints_t_ns = 0
        self._span_ns = span_ns
        self._t_robot_last_us: int | None = None
        self._t_robot_wraps = 0

    def describe(self) -> dict[str, Any]:
        return {"kind": "can", "profile": self.profile_name, "euler_seq": self.euler_seq}

    def feed(
        self, arbitration_id: int, data: bytes, t_host_ns: int, extended: bool = False, remote: bool = False
    ) -> RobotSample | None:
        """Take one frame; return a pose when it completes a pose set."""
        self.stats["frames"] += 1
        if remote:
            self.stats["remote_frames"] += 1
            return None
        role = None if extended else self._role.get(arbitration_id)
        if role is None:
            self.stats["unknown_ids"] += 1
            return None
        frame_set, index = role
        try:
            signals = self.db.decode_message(arbitration_id, bytes(data), decode_choices=False)
        except (cantools.database.DecodeError, ValueError, KeyError, IndexError):
            self.stats["bad_frames"] += 1
            return None
        complete = frame_set.add(index, signals, t_host_ns)
        if complete is None:
            return None
        if frame_set is self._joint_set:
            self._joints_rad = np.radians([complete[s] for s in self.profile.joint_signals])
            self._joints_t_ns = t_host_ns
            self.stats["joint_sets"] += 1
            return None
        try:
            position_m, quat, t_robot_us = self.profile.to_pose(complete, self.euler_seq)
        except ValueError:
            self.stats["bad_poses"] += 1
            return None
        self.stats["poses"] += 1
        fresh = self._joints_rad is not None and t_host_ns - self._joints_t_ns <= self._span_ns
        return RobotSample(
            t_robot_ns=t_host_ns if t_robot_us is None else self._unwrap_us(t_robot_us) * 1000,
            t_host_ns=t_host_ns,
            position_m=position_m,
            quaternion_wxyz=quat,
            joints_rad=self._joints_rad.copy() if fresh else None,
        )

    def _unwrap_us(self, t_us: int) -> int:
        if self._t_robot_last_us is not None and t_us < self._t_robot_last_us - (1 << 31):
            self._t_robot_wraps += 1
        self._t_robot_last_us = t_us
        return t_us + (self._t_robot_wraps << 32)

    def feed_raw(self, raw: bytes, t_host_ns: int) -> RobotSample | None:
        """Take one recorded frame (`pack_can_frame` layout), as replay does."""
        arbitration_id, data, extended, remote, error = unpack_can_frame(raw)
        if error:
            self.stats["frames"] += 1
            self.stats["error_frames"] += 1
            return None
        return self.feed(arbitration_id, data, t_host_ns, extended, remote)
