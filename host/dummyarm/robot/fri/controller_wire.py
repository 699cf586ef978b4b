"""What an emulated controller puts on the wire, and the kernel's stamp on what comes back.

`monitoring_message` builds one FRIMonitoringMessage from a `JointState` (what the controller
measures at a send period) and the session's counters; `receive_stamped` reads a reply with the
kernel's receive time (SO_TIMESTAMPNS), which judges its latency. Split from `emulator`, which
keeps the session's states, the judging of replies and the pacing.
"""

from __future__ import annotations

import math
import socket
import struct
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from dummyarm.errors import DummyarmError
from dummyarm.robot.fri import fri_pb2
from dummyarm.robot.fri.messages import LBR_MONITORING_MESSAGE_ID, MAX_DATAGRAM_BYTES, Quality, SessionState
from dummyarm.robot.kinematics import N_JOINTS

_SEQ_MOD = 1 << 32
COMMANDING = (SessionState.COMMANDING_WAIT, SessionState.COMMANDING_ACTIVE)
# Linux's SO_TIMESTAMPNS (= SCM_TIMESTAMPNS; the socket module does not name it): the kernel
# stamps each datagram with CLOCK_REALTIME as it arrives.
_SO_TIMESTAMPNS = 35
_KERNEL_STAMPS = sys.platform.startswith("linux")
_TIMESPEC = struct.Struct("@qq")


@dataclass(frozen=True)
class JointState:
    """What the controller measures at one send period (SI units)."""

    position_rad: Sequence[float]
    torque_nm: Sequence[float] | None = None
    timestamp_ns: int | None = None  # controller clock; None: the emulator's `clock_ns`
    ipo_position_rad: Sequence[float] | None = None  # interpolator set point; None: position_rad
    external_torque_nm: Sequence[float] | None = None


def quality_from_on_time(fraction: float) -> int:
    """Connection quality for the fraction of expected replies that came on time."""
    if fraction >= 0.98:
        return Quality.EXCELLENT
    if fraction >= 0.9:
        return Quality.GOOD
    if fraction >= 0.6:
        return Quality.FAIR
    return Quality.POOR


def _joint_vector(values: Sequence[float], what: str) -> list[float]:
    out = [float(v) for v in values]
    if len(out) != N_JOINTS or not all(map(math.isfinite, out)):
        raise DummyarmError(f"the joint source gave {what} {values!r}; it must be {N_JOINTS} finite numbers")
    return out


def enable_kernel_stamps(sock: socket.socket) -> None:
    if _KERNEL_STAMPS:
        sock.setsockopt(socket.SOL_SOCKET, _SO_TIMESTAMPNS, 1)


def receive_stamped(sock: socket.socket) -> tuple[bytes, int | None]:
    """One datagram and the kernel's CLOCK_REALTIME stamp of its arrival (None without one)."""
    data, ancillary, _, _ = sock.recvmsg(MAX_DATAGRAM_BYTES + 1, 64)
    for level, kind, value in ancillary:
        if level == socket.SOL_SOCKET and kind == _SO_TIMESTAMPNS and len(value) >= _TIMESPEC.size:
            sec, nsec = _TIMESPEC.unpack_from(value)
            return data, sec * 1_000_000_000 + nsec
    return data, None


def monitoring_message(
    js: JointState,
    clock_ns: Callable[[], int],
    counters: tuple[int, int, int, int],
    cycle: tuple[int, int, int],
) -> tuple[fri_pb2.FRIMonitoringMessage, list[float]]:
    """The message for one send period, and the interpolator joints it carries.

    counters: (sequenceCounter, the client's last sequenceCounter, session state, quality);
    cycle: (send period ms, receive multiplier, client command mode).
    """
    seq, client_seq, session_state, quality = counters
    send_period_ms, receive_multiplier, client_command_mode = cycle
    position = _joint_vector(js.position_rad, "joint positions")
    ipo = position
    if js.ipo_position_rad is not None:
        ipo = _joint_vector(js.ipo_position_rad, "interpolator positions")
    t_ns = clock_ns() if js.timestamp_ns is None else int(js.timestamp_ns)
    msg = fri_pb2.FRIMonitoringMessage()
    msg.header.messageIdentifier = LBR_MONITORING_MESSAGE_ID
    msg.header.sequenceCounter = seq
    msg.header.reflectedSequenceCounter = client_seq
    info = msg.robotInfo
    info.numberOfJoints = N_JOINTS
    info.safetyState = fri_pb2.NORMAL_OPERATION
    info.driveState.extend([fri_pb2.ACTIVE] * N_JOINTS)
    info.operationMode = fri_pb2.AUTOMATIC_MODE
    info.controlMode = fri_pb2.CARTESIAN_IMPEDANCE
    data = msg.monitorData
    data.measuredJointPosition.value.extend(position)
    # Torques always go out (zeros when the source has none): the vendor's client and the ROS 2
    # stacks read them unconditionally.
    zeros = [0.0] * N_JOINTS
    torque = zeros if js.torque_nm is None else _joint_vector(js.torque_nm, "torques")
    external = zeros if js.external_torque_nm is None else _joint_vector(js.external_torque_nm, "torques")
    data.measuredTorque.value.extend(torque)
    data.commandedTorque.value.extend(torque)
    data.externalTorque.value.extend(external)
    data.timestamp.sec = (t_ns // 1_000_000_000) % _SEQ_MOD
    data.timestamp.nanosec = t_ns % 1_000_000_000
    conn = msg.connectionInfo
    conn.sessionState = session_state
    conn.quality = quality
    conn.sendPeriod = send_period_ms
    conn.receiveMultiplier = receive_multiplier
    ipo_data = msg.ipoData
    ipo_data.jointPosition.value.extend(ipo)
    ipo_data.clientCommandMode = client_command_mode
    ipo_data.overlayType = fri_pb2.JOINT if session_state in COMMANDING else fri_pb2.NO_OVERLAY
    ipo_data.trackingPerformance = 1.0
    return msg, ipo
