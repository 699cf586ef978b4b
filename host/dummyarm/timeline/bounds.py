"""The per-sample error bounds a timeline stated, tallied for the session's 99 % bound.

If every stamp's error is within its own bound, the bounds' 99th percentile is a bound that holds
for at least 99 % of the stamps. Kept as a histogram on a 1 % log scale (constant memory however
long the session), read from the upper edge of a bin, so the percentile is never understated.
"""

from __future__ import annotations

import math

import numpy as np

_LOW_S = 1e-6  # bounds below 1 us count as 1 us
_RATIO = 1.01
_BINS = 2400  # 1 us .. about 23 000 s; beyond: the last bin, read as unbounded


class BoundTally:
    def __init__(self) -> None:
        self._counts = np.zeros(_BINS + 1, np.int64)  # the last bin: infinite or beyond the scale
        self.n = 0
        self.max_s = 0.0

    def add(self, bound_s: float) -> None:
        self.n += 1
        self.max_s = max(self.max_s, bound_s)
        if not math.isfinite(bound_s):
            self._counts[_BINS] += 1
            return
        k = 0 if bound_s <= _LOW_S else math.ceil(math.log(bound_s / _LOW_S, _RATIO))
        self._counts[min(k, _BINS)] += 1

    def quantile_s(self, q: float = 0.99) -> float:
        """A bound at least as large as the q-quantile of those added (inf: none yet)."""
        if not self.n:
            return math.inf
        k = int(np.searchsorted(np.cumsum(self._counts), math.ceil(q * self.n)))
        return math.inf if k >= _BINS else _LOW_S * _RATIO**k
