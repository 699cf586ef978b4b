"""An emulated AgileX PiPER arm: its end-pose and joint feedback frames on a python-can bus.

Frames are encoded by cantools from the same `piper.dbc` the `can` stream decodes with, and sent
in the arm's order (end pose 0x2A2-0x2A4, then joints 0x2A5-0x2A7) once per period. The twin
gives the state through a callback; `start()` paces to the wall clock, `send_once()` is for a
simulation that steps itself.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import can
import cantools
import numpy as np
from scipy.spatial.transform import Rotation

from dummyarm.errors import DummyarmError
from dummyarm.robot.can.frames import PROFILES

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class PiperState:
    """The arm's feedback at one instant, in the PiPER's units (mm, deg)."""

    position_mm: Sequence[float]  # X, Y, Z of the end pose
    rotation_deg: Sequence[float]  # RX, RY, RZ
    joints_deg: Sequence[float] | None = None  # J1..J6

    @classmethod
    def from_pose(
        cls,
        position_m: Sequence[float],
        quaternion_wxyz: Sequence[float],
        joints_rad: Sequence[float] | None = None,
        euler_seq: str = "xyz",
    ) -> PiperState:
        """From an SI pose, with the same Euler convention the `can` stream decodes with."""
        rotation = Rotation.from_quat(np.asarray(quaternion_wxyz, dtype=float), scalar_first=True)
        return cls(
            position_mm=tuple(np.asarray(position_m, dtype=float) * 1e3),
            rotation_deg=tuple(rotation.as_euler(euler_seq, degrees=True)),
            joints_deg=None if joints_rad is None else tuple(np.degrees(np.asarray(joints_rad, dtype=float))),
        )


_PROFILE = PROFILES["piper"]
_DB = cantools.database.load_file(str(_PROFILE.dbc))
_POSE_MESSAGES = [_DB.get_message_by_name(n) for n in _PROFILE.pose_messages]
_JOINT_MESSAGES = [_DB.get_message_by_name(n) for n in _PROFILE.joint_messages]


def piper_frames(state: PiperState) -> list[can.Message]:
    """The feedback frames for `state`, in the order the arm sends them (pose, then joints)."""
    x, y, z = state.position_mm
    rx, ry, rz = state.rotation_deg
    values = [{"X": x, "Y": y}, {"Z": z, "RX": rx}, {"RY": ry, "RZ": rz}]
    messages = list(_POSE_MESSAGES)
    if state.joints_deg is not None:
        j = list(state.joints_deg)
        values += [{"J1": j[0], "J2": j[1]}, {"J3": j[2], "J4": j[3]}, {"J5": j[4], "J6": j[5]}]
        messages += _JOINT_MESSAGES
    return [
        can.Message(arbitration_id=m.frame_id, data=m.encode(v), is_extended_id=False)
        for m, v in zip(messages, values, strict=True)
    ]


class EmulatedPiper:
    """Sends PiPER feedback frames for `state_source()` on `bus` at `rate_hz`."""

    def __init__(
        self, bus: can.BusABC, state_source: Callable[[], PiperState], rate_hz: float = 200.0
    ) -> None:
        if not 0 < rate_hz <= 1000:
            raise DummyarmError(f"PiPER feedback rate must be in (0, 1000] Hz; got {rate_hz}")
        self.bus = bus
        self.state_source = state_source
        self.rate_hz = rate_hz
        self.stats: Counter[str] = Counter()
        self._running = threading.Event()
        self._thread: threading.Thread | None = None

    def send_once(self) -> None:
        for frame in piper_frames(self.state_source()):
            try:
                self.bus.send(frame)
            except can.CanError as e:  # a full or unplugged bus: count, keep the cadence
                self.stats["send_errors"] += 1
                log.debug("emulated PiPER cannot send: %s", e)
                return
            self.stats["frames"] += 1
        self.stats["cycles"] += 1

    def start(self) -> None:
        if self._thread is not None:
            return
        self._running.set()
        self._thread = threading.Thread(target=self._run, name="emulated-piper", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        period_s = 1.0 / self.rate_hz
        next_s = time.monotonic()
        while self._running.is_set():
            self.send_once()
            next_s += period_s
            delay = next_s - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            else:
                next_s = time.monotonic()

    def stop(self) -> None:
        self._running.clear()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None
