"""The decoders a session was captured with: described in meta.json, rebuilt for replay.

Replay runs the recorded raw units through the very classes the live streams use
(`dummyarm.dummy.protocol.decode_wire` for serial frames, `FriPoseDecoder` for FRI datagrams,
`CanPoseDecoder` for CAN frames), configured as meta.json says the capture was.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from dummyarm.errors import DummyarmError
from dummyarm.robot.stream import RobotSample, RobotStream


def describe_robot(robot: RobotStream) -> dict[str, Any]:
    """How `robot` turns its wire units into poses, enough to rebuild the decoder."""
    return {"kind": None} if robot.decoder is None else robot.decoder.describe()


def robot_decoder(config: dict[str, Any]) -> Callable[[bytes, int], RobotSample | None]:
    """A fresh decoder for a meta.json robot config: (raw unit, t_host_ns) -> a pose or None."""
    kind = config.get("kind")
    if kind == "fri":
        from dummyarm.robot.fri.decoder import FriPoseDecoder
        from dummyarm.robot.kinematics import TcpTransform

        tcp = TcpTransform(tuple(config["tcp_offset_m"]), tuple(config["tcp_quaternion_wxyz"]))
        return FriPoseDecoder(tcp, config["use_measured_cartesian_pose"]).decode
    if kind == "can":
        from dummyarm.robot.can.frames import CanPoseDecoder

        return CanPoseDecoder(config["profile"], euler_seq=config["euler_seq"]).feed_raw
    raise DummyarmError(f"meta.json names no robot decoder this version knows ({kind!r})")
