"""The base of every device stream on the bench, and the raw record each one taps to the capture.

In the spirit of python-can's Bus: a source implements one receive hook,
`_recv_internal(timeout)`, and the base class owns the timeout loop, the counters, the raw-byte
tap that capture records, and closing on `with`. Sources are registered by name (`serial` for
the dummy; `fri`, `can` for the robot) and imported only when asked.
"""

from __future__ import annotations

import importlib
import time
from abc import ABC, abstractmethod
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

from dummyarm.errors import DummyarmError


@dataclass(frozen=True, slots=True)
class RawRecord:
    """One unit as it came off the wire (a serial frame, a datagram, a CAN frame)."""

    source: str  # "serial", "fri" or "can"
    t_host_ns: int  # host monotonic clock when it was received
    data: bytes  # the bytes exactly as received (serial: one frame with its 0x00 delimiter)
    ok: bool = True  # False when the decoder rejected it (it is recorded all the same)


T = TypeVar("T")


class Stream(ABC, Generic[T]):
    """A source of records with one receive hook; counters in `stats`, raw bytes to `raw_tap`."""

    kind: str = "stream"
    # What the device said about itself, recorded in meta.json; None when it said nothing.
    info: Any = None

    def __init__(self) -> None:
        self.stats: Counter[str] = Counter()
        self.raw_tap: Callable[[RawRecord], None] | None = None
        self._closed = False

    @abstractmethod
    def _recv_internal(self, timeout: float | None) -> T | None:
        """Return the next record, or None when `timeout` seconds passed without one."""

    def recv(self, timeout: float | None = None) -> T | None:
        """The next record, waiting at most `timeout` seconds (None: wait for ever)."""
        if self._closed:
            raise DummyarmError(f"{self.kind} stream is closed")
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            remaining = None if deadline is None else max(0.0, deadline - time.monotonic())
            record = self._recv_internal(remaining)
            if record is not None:
                return record
            if deadline is not None and time.monotonic() >= deadline:
                return None

    @property
    def source(self) -> str:
        """What produces the records, as meta.json names it (a wrapper names what it wraps)."""
        return type(self).__name__

    def _tap(self, record: RawRecord) -> None:
        if self.raw_tap is not None:
            self.raw_tap(record)

    def close(self) -> None:
        self._closed = True

    def __enter__(self) -> Stream[T]:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def open_source(table: dict[str, tuple[str, str]], what: str, name: str, **kwargs: Any) -> Any:
    """Import and open source `name` from a registry of name -> (module, class)."""
    try:
        module, cls = table[name]
    except KeyError:
        raise DummyarmError(f"unknown {what} source {name!r}; known: {', '.join(sorted(table))}") from None
    return getattr(importlib.import_module(module), cls)(**kwargs)
