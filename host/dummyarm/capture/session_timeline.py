"""The session's one timeline: every sample of every stream judged, stamped or quarantined.

Each device clock has its own `DeviceTimeline` (dummyarm.timeline). What it settles comes
back here in stream order: accepted samples with their stamps (kept strictly increasing by
`MonotonicStamps`), quarantined ones with their reason and time (recorded raw only, listed in
meta.json), a backlog queued before the capture (drained, counted) and new clock segments (an
event, and a problem: the session is then not consistent end to end).
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Iterator
from dataclasses import asdict
from typing import Any, Generic, TypeVar

from dummyarm.dummy.link import DummySample
from dummyarm.robot.stream import RobotSample
from dummyarm.timeline import BACKLOG, OK, DeviceTimeline, MonotonicStamps, Placed

T = TypeVar("T")
MAX_LISTED = 200  # quarantined samples listed one by one in meta.json; the count keeps the total

# A Mega's ceramic resonator is good to ~0.5 %; a robot controller's clock to ~0.01 %.
DUMMY_MAX_DRIFT_PPM = 10_000.0
ROBOT_MAX_DRIFT_PPM = 1_000.0
# The least one-way delay a stream's transport may have, which one-way samples cannot see:
# USB full-speed polls every 1 ms; FRI runs over a direct Ethernet link.
DUMMY_LATENCY_FLOOR_S = 1e-3
ROBOT_LATENCY_FLOOR_S = 0.5e-3
# The dummy's stamp (micros() at the sampling tick) precedes its frame on the host by its
# conversions and the frame's time on the wire as well (the firmware in simavr: 2.7 ms), which
# only a round trip measures: the dummy's stream opens once one came (PINGs every second), or
# after this without one.
DUMMY_ROUND_TRIP_WAIT_S = 1.5


class StreamTimeline(Generic[T]):
    """One stream's clock on the session timeline, with its counts."""

    def __init__(self, kind: str, started_host_ns: int, timeline: DeviceTimeline[T]) -> None:
        self.kind, self.started_host_ns, self.clock = kind, started_host_ns, timeline
        self.stamps = MonotonicStamps()
        self.counts: Counter[str] = Counter()
        self.quarantined: list[dict[str, Any]] = []
        self.events: list[str] = []  # new segments and drained backlogs, for the session's events
        self._segments_seen = 0

    def _t_s(self, t_host_ns: int) -> float:
        return (t_host_ns - self.started_host_ns) * 1e-9

    def settle(self, placed: list[Placed[T]], device_ns: Any) -> Iterator[tuple[T, int]]:
        """(sample, stamp ns) for each accepted one; the rest counted and listed."""
        for p in placed:
            if p.segment > self._segments_seen:
                self._segments_seen = p.segment
                self.counts["segments"] += 1
                self.events.append(
                    f"{self._t_s(p.t_recv_ns):.3f} s {self.kind}: clock jumped; new timeline segment"
                )
            if p.verdict == OK:
                yield p.item, self.stamps(p.stamp_ns, device_ns(p.item))
            elif p.verdict == BACKLOG:
                if not self.counts["backlog"]:
                    self.events.append(
                        f"{self._t_s(p.t_recv_ns):.3f} s {self.kind}: "
                        "samples queued before the capture drained"
                    )
                self.counts["backlog"] += 1
            else:
                self.counts["quarantined"] += 1
                if len(self.quarantined) < MAX_LISTED:
                    self.quarantined.append({"t_s": round(self._t_s(p.t_recv_ns), 6), "reason": p.reason})

    def problems(self) -> list[str]:
        out = []
        if self.counts["quarantined"]:
            first = self.quarantined[0]
            out.append(
                f"{self.kind}: {self.counts['quarantined']} samples quarantined (kept raw only); "
                f"first at {first['t_s']:.3f} s: {first['reason']}"
            )
        if self.counts["segments"]:
            out.append(
                f"{self.kind}: the device clock jumped {self.counts['segments']} time(s); timeline segments"
            )
        return out

    def quality(self) -> dict[str, Any] | None:
        if not self.clock.ready:
            return None
        q = asdict(self.clock.quality())
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in q.items()}

    def meta(self) -> dict[str, Any]:
        return {
            "quarantined": self.counts["quarantined"],
            "quarantined_samples": self.quarantined,
            "backlog_drained": self.counts["backlog"],
            "segments": 1 + self.counts["segments"],
        }


class SessionTimeline:
    """The dummy's and the robot's clocks, mapped onto the host clock of one session."""

    def __init__(self, started_host_ns: int, dummy_latency_floor_s: float | None = None) -> None:
        floor_s = DUMMY_LATENCY_FLOOR_S if dummy_latency_floor_s is None else dummy_latency_floor_s
        self.dummy: StreamTimeline[DummySample] = StreamTimeline(
            "dummy",
            started_host_ns,
            DeviceTimeline(
                max_drift_ppm=DUMMY_MAX_DRIFT_PPM,
                counter_mod=1 << 16,
                latency_floor_s=floor_s,
                round_trip_wait_s=DUMMY_ROUND_TRIP_WAIT_S,
            ),
        )
        self.robot: StreamTimeline[RobotSample] = StreamTimeline(
            "robot",
            started_host_ns,
            DeviceTimeline(
                max_drift_ppm=ROBOT_MAX_DRIFT_PPM, counter_mod=1 << 32, latency_floor_s=ROBOT_LATENCY_FLOOR_S
            ),
        )

    def dummy_samples(self, s: DummySample) -> Iterator[tuple[DummySample, int]]:
        placed = self.dummy.clock.feed(s, s.t_device_us * 1000, s.t_host_ns, s.seq)
        return self.dummy.settle(placed, _dummy_ns)

    def robot_samples(self, s: RobotSample) -> Iterator[tuple[RobotSample, int]]:
        placed = self.robot.clock.feed(s, s.t_robot_ns, s.t_host_ns, s.sequence)
        return self.robot.settle(placed, _robot_ns)

    def round_trip(self, t_host_send_ns: int, t_device_us: int, t_host_recv_ns: int) -> None:
        self.dummy.clock.observe_round_trip(t_host_send_ns, t_device_us * 1000, t_host_recv_ns)

    def flush(self) -> tuple[list[tuple[DummySample, int]], list[tuple[RobotSample, int]]]:
        """The end: what the look-ahead and the opening hold still keep."""
        return (
            list(self.dummy.settle(self.dummy.clock.flush(), _dummy_ns)),
            list(self.robot.settle(self.robot.clock.flush(), _robot_ns)),
        )

    def problems(self) -> list[str]:
        return self.dummy.problems() + self.robot.problems()

    def take_events(self) -> list[str]:
        out = self.dummy.events + self.robot.events
        self.dummy.events, self.robot.events = [], []
        return out


def _dummy_ns(s: DummySample) -> int:
    return s.t_device_us * 1000


def _robot_ns(s: RobotSample) -> int:
    return s.t_robot_ns
