"""Sample stamps that keep the order the device took the samples in.

A stream's stamps come from a clock mapping that improves as evidence arrives: before the
first fit they are receive times (late by the transport latency), after it the mapped instants,
and each refit may move the offset a little. A correction that moved stamps backwards would put
later samples before earlier ones, which breaks interpolation and every estimator that walks the
path in time. Like NTP, which slews rather than steps, a backward correction is absorbed here by
letting the stamps advance at 90 % of the device's own elapsed time until they meet the mapping;
forward corrections pass at once.
"""

from __future__ import annotations

SLEW_FRACTION = 0.9  # far below any real clock rate error (a Mega's resonator: ~0.1 %)


class MonotonicStamps:
    """Turn (mapped host ns, device ns) pairs into strictly increasing host ns."""

    def __init__(self) -> None:
        self._last_out_ns: int | None = None
        self._last_device_ns = 0

    def __call__(self, mapped_ns: int, device_ns: int) -> int:
        out = mapped_ns
        if self._last_out_ns is not None:
            elapsed_ns = device_ns - self._last_device_ns
            floor = self._last_out_ns + max(1, int(SLEW_FRACTION * elapsed_ns))
            out = max(mapped_ns, floor)
        self._last_out_ns, self._last_device_ns = out, device_ns
        return out
