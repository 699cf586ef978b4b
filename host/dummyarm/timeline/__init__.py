"""The session's timeline of one device clock: every sample judged, stamped with its error bound.

`device.DeviceTimeline` judges each sample (the verdicts, the look-ahead, the segments) against
`envelope.Envelope`, the minimum-delay line and each stamp's bound; `opening.OpeningHold` holds a
segment's first samples until the line can be fitted and tells a backlog from them; `bounds`
tallies the stated bounds for the session's 99 % bound; `samples` has the sample and its fate;
`monotonic.MonotonicStamps` keeps the stamps in the order the device took the samples while
the mapping is refitted.
This is the one clock model: capture feeds each device's samples through it.
"""

from dummyarm.timeline.device import DeviceTimeline
from dummyarm.timeline.monotonic import MonotonicStamps
from dummyarm.timeline.samples import BACKLOG, OK, QUARANTINED, Placed, TimelineQuality

__all__ = ["BACKLOG", "OK", "QUARANTINED", "DeviceTimeline", "MonotonicStamps", "Placed", "TimelineQuality"]
