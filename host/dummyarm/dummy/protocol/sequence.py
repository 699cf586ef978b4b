"""Counting lost samples from `seq` and unwrapping the device's u32 microsecond clock."""

from __future__ import annotations


class SeqTracker:
    """Gaps in SAMPLE seq (mod 2**16): a gap of k means k samples lost (docs/protocol.md).

    A seq that repeats or steps backwards is not a gap but a device that restarted or a stale
    frame; it is counted in `backwards` and the count restarts from it.
    """

    def __init__(self) -> None:
        self.last: int | None = None
        self.lost = 0
        self.gaps = 0
        self.backwards = 0

    def reset(self) -> None:
        self.last = None

    def update(self, seq: int, min_lost: int = 0) -> int:
        """Record `seq`; return how many samples were lost just before it.

        `min_lost` lets a caller that knows elapsed time (t_us / period) say more than 2**16
        samples went missing, which seq alone cannot show.
        """
        lost = 0
        if self.last is not None:
            step = (seq - self.last) & 0xFFFF
            if step == 0 or step > 0x8000:
                self.backwards += 1
            else:
                lost = step - 1
                if min_lost > lost:
                    lost += ((min_lost - lost + 0x8000) // 0x10000) * 0x10000
        self.last = seq
        if lost:
            self.gaps += 1
            self.lost += lost
        return lost


class Unwrapper:
    """Unwrap a u32 counter (the device's micros()) into a monotonic integer.

    A backwards jump of more than 2**31 is a wrap; smaller backwards steps are kept as they are
    (they are reordering or a device reset, which the caller handles).
    """

    def __init__(self, bits: int = 32) -> None:
        self._mod = 1 << bits
        self._half = 1 << (bits - 1)
        self._epoch = 0
        self._last: int | None = None

    def rebase(self, base: int) -> None:
        """Continue from `base` at the next value (a device that restarted its clock)."""
        self._epoch = base
        self._last = None

    def __call__(self, value: int) -> int:
        if self._last is not None and self._last - value > self._half:
            self._epoch += self._mod
        self._last = value
        return self._epoch + value
