"""What the identification loop adds to the session's record: its commands, estimate and events.

The loop runs beside the capture's writer thread; it hands these to the writer through the
capture's own queue (`CaptureConfig.inbox`) as `dummyarm.capture.lab_topics` annotations, each
stamped with the host receive time of the robot sample it answers. They become
`/robot/joint_command`, `/identify/estimate` and `/identify/events` (docs/capture.md).
"""

from __future__ import annotations

import math
import queue
from typing import Any

import numpy as np
from dummyarm.capture.lab_topics import EstimateUpdate, Event, JointCommand
from dummyarm.identify import limits
from dummyarm.identify.online import Snapshot
from dummyarm.session import msgs

# stops that protect the person or the robot, logged as warnings; the others end a lift normally
_NORMAL_STOPS = ("determined", "line_end")


def _finite(v: float) -> float:
    return float(v) if math.isfinite(v) else math.nan


def estimate_values(snap: Snapshot, rules: limits.StopRules) -> dict[str, float | bool]:
    """The fields of dummyarm_msgs/msg/ArmEstimate for one snapshot."""
    return {
        "l1_mm": _finite(snap.l1_mm),
        "l1_halfwidth_mm": _finite(snap.l1_halfwidth_mm),
        "l2_mm": _finite(snap.l2_mm),
        "l2_halfwidth_mm": _finite(snap.l2_halfwidth_mm),
        "shoulder_x_mm": _finite(snap.shoulder_xz_mm[0]),
        "shoulder_z_mm": _finite(snap.shoulder_xz_mm[1]),
        "elbow_x_mm": _finite(snap.elbow_xz_mm[0]),
        "elbow_z_mm": _finite(snap.elbow_xz_mm[1]),
        "q1_deg": _finite(snap.q1_deg),
        "q2_deg": _finite(snap.q2_deg),
        "elbow_travel_mm": _finite(snap.elbow_travel_mm),
        "l1_determined": bool(snap.flagged_determined),
        "determined": bool(limits.determined(snap, rules)),
    }


class CommandTap:
    """The commanding robot stream as the loop sees it: each command is also kept for the record."""

    def __init__(self, robot: Any) -> None:
        self.robot = robot
        self.last: np.ndarray | None = None

    def command_joints(self, joints_rad: np.ndarray | None) -> None:
        self.robot.command_joints(joints_rad)
        self.last = None if joints_rad is None else np.asarray(joints_rad, float)

    def __getattr__(self, name: str) -> Any:
        return getattr(self.robot, name)


class LoopRecorder:
    """Called once per robot sample the loop handled; queues what changed for the writer."""

    def __init__(self, inbox: queue.SimpleQueue, rules: limits.StopRules) -> None:
        self.inbox, self.rules = inbox, rules
        self._snapshot: Snapshot | None = None
        self._phase = "waiting"
        self._stopped = False
        self._put = inbox.put

    def after_sample(
        self, t_host_ns: int, tap: CommandTap, snapshot: Snapshot | None, commander: Any
    ) -> None:
        if tap.last is not None:
            self._put(JointCommand(t_host_ns, tuple(tap.last.tolist())))
            tap.last = None
        if snapshot is not None and snapshot is not self._snapshot:
            self._snapshot = snapshot
            self._put(EstimateUpdate(t_host_ns, estimate_values(snapshot, self.rules)))
        if commander is None:
            return
        if commander.stopped is not None and not self._stopped:
            self._stopped = True
            stop = commander.stopped
            level = msgs.LOG_INFO if stop.reason in _NORMAL_STOPS else msgs.LOG_WARN
            self._put(Event(t_host_ns, f"stop: {stop.reason}: {stop.detail}", level))
        if commander.phase != self._phase:
            self._phase = commander.phase
            self._put(Event(t_host_ns, f"phase: {commander.phase}"))

    def operator_stop(self, t_host_ns: int) -> None:
        """The operator's stop, said as it comes (the commander records it as its reason)."""
        self._put(Event(t_host_ns, "operator stop requested (Ctrl-C or SIGTERM)", msgs.LOG_WARN))
