"""The host clock every link stamps receive times with.

On the bench it is the monotonic clock. The twin can run a bench faster than real time by
installing its simulation clock here, so that receive times, sync and capture all live on one
consistent timeline without any of them knowing.
"""

from __future__ import annotations

import time
from collections.abc import Callable

_source: Callable[[], int] = time.monotonic_ns


def now_ns() -> int:
    """Host time in ns: time.monotonic_ns unless a simulation clock is installed."""
    return _source()


def install(source: Callable[[], int] | None) -> None:
    """Use `source` (ns) as the host clock; None restores the monotonic clock."""
    global _source
    _source = time.monotonic_ns if source is None else source
