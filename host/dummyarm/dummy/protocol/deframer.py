"""Split a byte stream into frames at 0x00 delimiters, decode them, resynchronise after damage.

The capture path feeds every chunk the serial port gives through here, so the work per frame is
one bytes.split, one C-level COBS decode, one CRC and one struct unpack.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass

from cobs import cobs

from dummyarm.dummy.protocol.frames import (
    MAX_ENCODED,
    Decoded,
    ErrorCode,
    Frame,
    FrameError,
    parse_body,
    type_name,
)

cobs_decode = cobs.decode
DecodeError = cobs.DecodeError


@dataclass(slots=True)
class Rejected:
    """A frame the decoder refused, with the bytes it arrived as (delimiter included)."""

    error: FrameError
    wire: bytes

    @property
    def code(self) -> ErrorCode:
        return self.error.code


@dataclass(slots=True)
class Discarded:
    """Bytes before the first delimiter of a stream joined mid-frame: not a frame at all."""

    wire: bytes


@dataclass(slots=True)
class Accepted:
    """A frame that passed every check, with its seq and the bytes it arrived as."""

    seq: int
    frame: Frame
    wire: bytes  # the frame exactly as received, delimiter included

    @property
    def type_name(self) -> str:
        return type_name(self.frame.TYPE)

    @property
    def decoded(self) -> Decoded:
        return Decoded(self.seq, self.frame)


class Deframer:
    """Feed arbitrary chunks; get `Accepted` and `Rejected` items in stream order.

    With `mid_stream=True` (a port just opened, or reopened with `reset()`), bytes before the
    first delimiter that do not decode are the tail of a frame never seen whole: they come out as
    one `Discarded` item, counted in `discarded_bytes`, not as an error. Otherwise a leading
    fragment is a frame like any other, rejected and counted. A run of more
    bytes than any frame can hold is dropped at once and reported as TOO_LONG when its delimiter
    comes, so memory stays bounded whatever arrives.

    `counters` holds `frames`, `bytes`, `empty` (0x00 with nothing before it: padding, not an
    error) and one entry per ErrorCode name.
    """

    def __init__(self, mid_stream: bool = False) -> None:
        self._counts: Counter[str] = Counter()  # everything but the two hot counts below
        self._bytes = 0
        self._frames = 0
        self._pending = b""
        self._overlong = 0  # bytes dropped from the current over-long run
        self._synced = not mid_stream

    @property
    def counters(self) -> Counter[str]:
        return self._counts + Counter(bytes=self._bytes, frames=self._frames)

    @property
    def pending_bytes(self) -> int:
        """Bytes of a frame not yet closed by its delimiter."""
        return len(self._pending) + self._overlong

    def reset(self, mid_stream: bool = True) -> None:
        """Forget a partial frame (after a reconnect); it is counted as discarded bytes."""
        self._counts["discarded_bytes"] += len(self._pending) + self._overlong
        self._pending = b""
        self._overlong = 0
        self._synced = not mid_stream

    def feed(self, chunk: bytes) -> list[Accepted | Rejected | Discarded]:
        """The frames `chunk` completes, in order (a list: cheaper than a generator per chunk)."""
        self._bytes += len(chunk)
        parts = (self._pending + chunk).split(b"\x00") if self._pending else chunk.split(b"\x00")
        self._pending = parts.pop()
        out: list[Accepted | Rejected | Discarded] = []
        if parts:
            if not self._synced:
                self._synced = True
                self._skip_tail(parts, out)
            append = out.append
            frames = 0
            for part in parts:
                # The hot path: a frame of plausible length that decodes.
                if not self._overlong and 0 < len(part) <= MAX_ENCODED:
                    try:
                        seq, frame = parse_body(cobs_decode(part))
                    except DecodeError as e:
                        append(self._reject(FrameError(ErrorCode.BAD_COBS, str(e)), part))
                    except FrameError as e:
                        append(self._reject(e, part))
                    else:
                        frames += 1
                        append(Accepted(seq, frame, part + b"\x00"))
                elif self._overlong:
                    append(
                        self._reject(
                            FrameError(ErrorCode.TOO_LONG, f"{self._overlong + len(part)} bytes"), part
                        )
                    )
                    self._overlong = 0
                elif not part:
                    self._counts["empty"] += 1
                else:
                    append(self._reject(FrameError(ErrorCode.TOO_LONG, f"{len(part)} bytes"), part))
            self._frames += frames
        if len(self._pending) > MAX_ENCODED:
            # Keep the tail only as a count: the frame is lost whatever follows.
            self._overlong += len(self._pending)
            self._pending = b""
        return out

    def _skip_tail(self, parts: list[bytes], out: list[Accepted | Rejected | Discarded]) -> None:
        """Joined mid-stream: bytes before the first delimiter that are no frame are the tail
        of one whose start was never seen (docs/protocol.md, Framing)."""
        lead = parts[0]
        if self._overlong or (lead and not _decodes(lead)):
            self._counts["discarded_bytes"] += len(lead) + self._overlong
            self._overlong = 0
            del parts[0]
            out.append(Discarded(lead + b"\x00"))

    def _reject(self, error: FrameError, part: bytes) -> Rejected:
        self._counts[error.code.name] += 1
        return Rejected(error, part + b"\x00")


def _decodes(part: bytes) -> bool:
    if len(part) > MAX_ENCODED:
        return False
    try:
        parse_body(cobs_decode(part))
    except (DecodeError, FrameError):
        return False
    return True
