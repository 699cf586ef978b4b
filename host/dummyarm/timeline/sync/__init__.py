"""One timeline: map each device's clock onto the host's monotonic clock."""

from dummyarm.timeline.sync.clock_sync import ClockSync, SyncQuality
from dummyarm.timeline.sync.monotonic import MonotonicStamps

__all__ = ["ClockSync", "MonotonicStamps", "SyncQuality"]
