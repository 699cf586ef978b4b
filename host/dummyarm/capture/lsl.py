"""Lab Streaming Layer outlets: the dummy's joints and the robot's pose, live, for LabRecorder.

`dummyarm capture --lsl` opens two outlets (pylsl, whose wheel carries liblsl):

- `dummyarm_joints` (type `MoCap`): the six calibrated joint angles in rad, names from
  hardware/params.toml, nominal 100 Hz (the firmware's rate);
- `dummyarm_robot_pose` (type `MoCap`): the TCP in the robot base frame, x y z in m and the
  orientation quaternion w x y z, irregular rate (FRI's send period is the robot's to set).

Each sample carries its sampling instant (the session's header.stamp) on LSL's clock: the host
clock's offset to `pylsl.local_clock()` is measured once as the outlets open (both are the
monotonic clock on the bench, so it is about zero there; the twin's simulation clock is not).
Channel labels, units and the session's source ids are in each stream's description, as the XDF
meta-data conventions have them.
"""

from __future__ import annotations

import socket
from collections.abc import Sequence
from typing import Any

import numpy as np

from dummyarm import clock
from dummyarm.errors import DummyarmError

JOINTS_NAME = "dummyarm_joints"
POSE_NAME = "dummyarm_robot_pose"
POSE_CHANNELS = (
    ("x_m", "PositionX", "meters"),
    ("y_m", "PositionY", "meters"),
    ("z_m", "PositionZ", "meters"),
    ("qw", "OrientationW", "normalized"),
    ("qx", "OrientationX", "normalized"),
    ("qy", "OrientationY", "normalized"),
    ("qz", "OrientationZ", "normalized"),
)


def _pylsl() -> Any:
    try:
        import pylsl
    except ImportError:
        raise DummyarmError("--lsl needs pylsl (it ships liblsl): pip install 'dummyarm[lsl]'") from None
    except (OSError, RuntimeError) as e:  # pylsl found, liblsl did not load
        raise DummyarmError(f"--lsl: pylsl could not load liblsl ({e})") from None
    return pylsl


def _info(
    pylsl: Any, name: str, channels: Sequence[tuple[str, str, str]], rate_hz: float, source: str
) -> Any:
    info = pylsl.StreamInfo(name, "MoCap", len(channels), rate_hz, pylsl.cf_double64, source)
    desc = info.desc()
    desc.append_child_value("manufacturer", "dummyarm")
    chans = desc.append_child("channels")
    for label, kind, unit in channels:
        ch = chans.append_child("channel")
        ch.append_child_value("label", label)
        ch.append_child_value("type", kind)
        ch.append_child_value("unit", unit)
    return info


class LslOutlets:
    """The two outlets; `dummy()` and `robot()` push one sample each (host-clock stamps in ns)."""

    def __init__(
        self, joint_names: Sequence[str], dummy_rate_hz: float = 100.0, source: str | None = None
    ) -> None:
        pylsl = _pylsl()
        source = source or f"dummyarm@{socket.gethostname()}"
        joints = [(f"{n}_rad", "JointAngle", "radians") for n in joint_names]
        try:
            self._joints = pylsl.StreamOutlet(
                _info(pylsl, JOINTS_NAME, joints, dummy_rate_hz, f"{source}/joints")
            )
            self._pose = pylsl.StreamOutlet(
                _info(pylsl, POSE_NAME, POSE_CHANNELS, pylsl.IRREGULAR_RATE, f"{source}/pose")
            )
        except Exception as e:  # liblsl's own errors (no usable network interface...)
            raise DummyarmError(f"--lsl: cannot open the LSL outlets: {e}") from None
        self._local_clock = pylsl.local_clock
        self.offset_s = pylsl.local_clock() - clock.now_ns() * 1e-9
        self.pushed = {"joints": 0, "pose": 0}

    def _stamp(self, t_ns: int) -> float:
        return t_ns * 1e-9 + self.offset_s

    def dummy(self, t_ns: int, angles_rad: np.ndarray) -> None:
        self._joints.push_sample(np.asarray(angles_rad, float).tolist(), self._stamp(t_ns))
        self.pushed["joints"] += 1

    def robot(self, t_ns: int, position_m: np.ndarray, quaternion_wxyz: np.ndarray) -> None:
        sample = [*np.asarray(position_m, float).tolist(), *np.asarray(quaternion_wxyz, float).tolist()]
        self._pose.push_sample(sample, self._stamp(t_ns))
        self.pushed["pose"] += 1

    def close(self) -> None:
        """Withdraw the outlets (an inlet sees the stream end)."""
        self._joints = self._pose = None
