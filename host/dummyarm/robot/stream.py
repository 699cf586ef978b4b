"""The robot's stream: TCP poses in the robot's base frame, from FRI, CAN or a recording.

Sources are registered by name (`fri`, `can`) and imported only when asked.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any

import numpy as np

from dummyarm.stream import RawRecord, Stream, open_source


@dataclass(frozen=True, slots=True)
class RobotSample:
    """One pose of the robot's tool centre point, in the robot's base frame (SI units)."""

    t_robot_ns: int  # the controller's own timestamp (FRI monitorData.timestamp); CAN: t_host_ns
    t_host_ns: int  # host monotonic clock when it was received
    position_m: np.ndarray  # (3,) TCP position
    quaternion_wxyz: np.ndarray  # (4,) TCP orientation, unit quaternion, scalar first
    joints_rad: np.ndarray | None = None  # measured joint positions where the robot sends them
    sequence: int | None = None  # the sender's message counter (FRI sequenceCounter); None: none
    measured_torque_nm: np.ndarray | None = None  # (7,) where the robot sends them (FRI)
    external_torque_nm: np.ndarray | None = None  # (7,) the controller's estimate of external torques


class PoseDecoder(ABC):
    """Turns a robot's wire units into poses, and says how, so replay can rebuild it."""

    @abstractmethod
    def describe(self) -> dict[str, Any]:
        """Its kind ("fri", "can") and settings, as meta.json keeps them (capture.decoders)."""


class RobotStream(Stream[RobotSample]):
    """A robot's stream of TCP poses.

    `decoder` is declared here (python-can's BusABC style): a source whose poses are decoded
    from raw units it records sets it; None means there is nothing to re-decode on replay.
    """

    kind = "robot"
    decoder: PoseDecoder | None = None


class WrappedRobotStream(RobotStream):
    """A robot stream in front of another: the one place a wrapper forwards what it does not change.

    The counters, the decoder and the device's info are the inner stream's (the base declares
    `decoder` and `info`, so they are copied, not forwarded); every raw unit the inner stream taps
    goes through `_raw(record)`, which passes it on unchanged unless a wrapper overrides it; any
    other attribute is the inner stream's. `owns_inner`: closing the wrapper closes the inner one.
    """

    def __init__(self, inner: RobotStream, owns_inner: bool) -> None:
        super().__init__()
        self.inner, self.owns_inner, self.stats = inner, owns_inner, inner.stats
        self.decoder, self.info = inner.decoder, inner.info
        inner.raw_tap = self._raw

    def _raw(self, record: RawRecord) -> None:
        self._tap(record)

    def _recv_internal(self, timeout: float | None) -> RobotSample | None:
        return self.inner.recv(timeout)

    @property
    def source(self) -> str:
        return self.inner.source

    def __getattr__(self, name: str) -> Any:
        return getattr(self.inner, name)

    def close(self) -> None:
        super().close()
        if self.owns_inner:
            self.inner.close()


# name -> (module, class); imported only when that source is opened.
ROBOT_SOURCES: dict[str, tuple[str, str]] = {
    "fri": ("dummyarm.robot.fri.client", "FriStream"),
    "can": ("dummyarm.robot.can.stream", "CanStream"),
}


def open_robot(name: str, **kwargs: Any) -> RobotStream:
    """Open the robot stream `name` (e.g. "fri" with port=30200, "can" with interface=...)."""
    return open_source(ROBOT_SOURCES, "robot", name, **kwargs)
