"""A raw serial capture played through the same decoder as the port (for tests: no CLI opens it).

A raw capture holds bytes only, no receive times, so `t_host_ns` is when this reader decoded the
frame; a recording with receive times (session.mcap) is replayed by the capture tools instead.
"""

from __future__ import annotations

import os
from collections import deque
from collections.abc import Iterator
from pathlib import Path

from dummyarm import clock
from dummyarm.dummy.link import DummyLink, DummySample
from dummyarm.dummy.links.samples import SampleAssembler
from dummyarm.dummy.protocol import Accepted, Deframer, Info, Sample
from dummyarm.errors import DummyarmError
from dummyarm.stream import RawRecord

CHUNK_BYTES = 1 << 16


class FileDummyLink(DummyLink):
    """Samples from a file of raw serial bytes. `recv` raises EOFError after the last one."""

    def __init__(self, path: str | os.PathLike[str]) -> None:
        super().__init__()
        self.path = Path(path)
        try:
            self._file = self.path.open("rb")
        except OSError as e:
            raise DummyarmError(f"cannot read the capture {self.path}: {e.strerror}") from None
        self.info: Info | None = None
        self._deframer = Deframer()
        self._assembler = SampleAssembler(self.stats, receive_times=False)  # decode times, not arrivals
        self._ready: deque[DummySample] = deque()
        self._eof = False

    def _recv_internal(self, timeout: float | None) -> DummySample | None:
        while not self._ready:
            if self._eof:
                raise EOFError(f"end of {self.path}")
            chunk = self._file.read(CHUNK_BYTES)
            if not chunk:
                self._eof = True
                if self._deframer.pending_bytes:
                    self.stats["truncated_bytes"] += self._deframer.pending_bytes
                continue
            self._decode(chunk, clock.now_ns())
        return self._ready.popleft()

    def _decode(self, chunk: bytes, t_host_ns: int) -> None:
        for item in self._deframer.feed(chunk):
            ok = isinstance(item, Accepted)
            self._tap(RawRecord("serial", t_host_ns, item.wire, ok=ok))
            if not ok:
                self.stats["rejected"] += 1
                self.stats[item.code.name] += 1
                continue
            seq, frame = item.seq, item.frame
            if isinstance(frame, Sample):
                sample = self._assembler.sample(seq, frame, t_host_ns)
                if sample is not None:  # None: content the firmware cannot send, counted
                    self._ready.append(sample)
            elif isinstance(frame, Info):
                self.info = frame
                self._assembler.period_us = frame.period_us
                if seq == 0 and self.stats["samples"]:
                    self._assembler.device_restarted(t_host_ns)

    def __iter__(self) -> Iterator[DummySample]:
        while True:
            try:
                yield self.recv()
            except EOFError:
                return

    def close(self) -> None:
        self._file.close()
        super().close()
