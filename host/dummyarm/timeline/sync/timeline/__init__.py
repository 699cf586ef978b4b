"""The session's timeline of one device clock: every sample judged, stamped with its error bound.

`device.DeviceTimeline` judges each sample (the verdicts, the look-ahead, the segments) against
`envelope.Envelope`, the minimum-delay line and each stamp's bound; `opening.OpeningHold` holds a
segment's first samples until the line can be fitted and tells a backlog from them; `bounds`
tallies the stated bounds for the session's 99 % bound; `samples` has the sample and its fate.
"""

from dummyarm.timeline.sync.timeline.device import DeviceTimeline
from dummyarm.timeline.sync.timeline.samples import BACKLOG, OK, QUARANTINED, Placed, TimelineQuality

__all__ = ["BACKLOG", "OK", "QUARANTINED", "DeviceTimeline", "Placed", "TimelineQuality"]
