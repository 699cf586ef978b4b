"""A device sample as the timeline judges it, and the fate it is given."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Generic, TypeVar

T = TypeVar("T")

OK, QUARANTINED, BACKLOG = "ok", "quarantined", "backlog"
LATE = "received late by"  # the reason a sample is held, not refused
BELOW = "below the clock model by"  # held until a second sample lowers the line, or refused


@dataclass(frozen=True, slots=True)
class Placed(Generic[T]):
    """A sample's fate: `stamp_ns` is the host time of its device instant (None unless OK)."""

    item: T
    verdict: str  # OK, QUARANTINED or BACKLOG
    stamp_ns: int | None
    t_recv_ns: int
    reason: str = ""
    segment: int = 0
    bound_s: float = math.inf  # the stamp's error is within this (OK samples)


@dataclass(frozen=True, slots=True)
class TimelineQuality:
    """How well the mapping is known, for the status line and meta.json."""

    offset_s: float  # host - device at the latest window
    drift_ppm: float  # positive: the device's clock runs fast against the host's
    uncertainty_s: float  # bound that holds for >= 99 % of the stamps so far; inf: none yet
    uncertainty_now_s: float  # the bound of a stamp placed now; inf: no fit yet
    uncertainty_max_s: float  # the largest bound any stamp had
    windows: int
    segments: int
    round_trips: int  # used now (of the last envelope.ROUND_TRIPS_KEPT measured)
    round_trips_measured: int  # every PONG the host timed
    round_trips_rejected: int  # measured, not used: longer than round_trip_limit_s, or negative
    round_trip_limit_s: float  # a longer round trip says less than the latency floor
    min_round_trip_s: float | None


@dataclass(slots=True)
class Obs(Generic[T]):
    """One sample under judgement: its device clock, its host receive time, its counter."""

    item: T
    t_ns: int  # device clock
    h_ns: int  # host receive time
    counter: int | None
    reason: str = ""
    # device clock of the first sample of the run of early reads this one came in (`read_early`);
    # its own t_ns when it was read on its own
    burst_t_ns: int = 0

    @property
    def d_s(self) -> float:
        return (self.h_ns - self.t_ns) * 1e-9


def read_early(t_ns: int, h_ns: int, prev_t_ns: int, prev_h_ns: int) -> bool:
    """Whether a sample (a message) was read in less than half the time its device's clock says
    it was taken after the previous one: both came in one read, or the previous one waited in a
    queue (a reader that stalled drains its backlog faster than the device made it). A run of such
    reads spanning more than a few samples is a backlog: their receive times are the reader's."""
    return 2 * (h_ns - prev_h_ns) < t_ns - prev_t_ns
