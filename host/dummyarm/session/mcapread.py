"""Reading session.mcap back, whatever happened to it since: cut short, damaged inside, or with
bytes after its end.

Records are framed here (opcode, length, body) and parsed by mcap's own record classes, so one
damaged record costs that record and no more: a chunk whose CRC or compression fails is skipped
by its length and reading goes on with the next (its messages are lost, and said to be). A
crash leaves a file without its footer: every complete chunk reads, and the missing end is
reported. Bytes after the footer's closing magic (a copy that went wrong, a disk image's
padding) are counted without being read. What stops the read is a record whose framing cannot
be trusted (a length beyond the file or beyond any record a session writes).
"""

from __future__ import annotations

import io
import os
import struct
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import zstandard
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, Footer, Message, Schema
from mcap.stream_reader import MAGIC_SIZE, breakup_chunk
from mcap_ros2.decoder import DecoderFactory

from dummyarm.errors import DummyarmError

_MAGIC = b"\x89MCAP0\r\n"
_FRAME = struct.Struct("<BQ")  # opcode, record length
# No record of a session comes near this; a larger length field is damage, not data, and must
# not make the reader allocate it.
RECORD_LIMIT_BYTES = 64 * 1024 * 1024
_PARSE_ERRORS = (McapError, EOFError, ValueError, KeyError, IndexError, struct.error, UnicodeDecodeError)


@dataclass(frozen=True)
class LostChunk:
    """A chunk skipped as damaged: where it is, the log times its header claims, and why."""

    offset: int
    start_log_ns: int
    end_log_ns: int
    reason: str


@dataclass
class McapContents:
    """Decoded messages by topic, as (log_time_ns, message) pairs, and how the file ended."""

    topics: dict[str, list[tuple[int, Any]]]
    schemas: dict[str, str]  # topic -> datatype
    complete: bool  # the file has its footer (the capture finished it)
    problem: str | None  # why reading stopped early, when it did
    lost_chunks: list[LostChunk] = field(default_factory=list)
    damaged_records: int = 0  # records outside chunks that did not parse, or whose channel was lost
    trailing_bytes: int = 0  # after the footer's closing magic
    end_offset: int = 0  # where the MCAP itself ends

    def damage(self) -> list[str]:
        """One line per kind of damage found (lost chunks, unreadable records, trailing bytes)."""
        out = [
            f"the chunk at byte {c.offset} is damaged ({c.reason}); its messages are lost"
            for c in self.lost_chunks
        ]
        if self.damaged_records:
            out.append(
                f"{self.damaged_records} record(s) did not parse or lost their channel, and were skipped"
            )
        if self.trailing_bytes:
            out.append(
                f"{self.trailing_bytes} bytes follow the MCAP's end (byte {self.end_offset}); "
                "they are not part of the recording and were ignored"
            )
        return out


def _reason(e: BaseException) -> str:
    return f"{type(e).__name__}: {e}" if str(e) else type(e).__name__


class _Records:
    """(offset, opcode, body) of each record of a file in turn; `problem` says why it stopped."""

    def __init__(self, f: Any, size: int) -> None:
        self.f, self.size = f, size
        self.offset = MAGIC_SIZE
        self.problem: str | None = None
        self.footer_end: int | None = None

    def __iter__(self) -> Iterator[tuple[int, int, bytes]]:
        while self.footer_end is None:
            start = self.offset
            head = self.f.read(_FRAME.size)
            if len(head) < _FRAME.size:
                self.problem = (
                    "the file ends without its footer" if not head else "the file ends inside a record"
                )
                return
            opcode, length = _FRAME.unpack(head)
            if length > min(RECORD_LIMIT_BYTES, self.size - start - _FRAME.size):
                self.problem = f"the record at byte {start} claims {length} bytes " + (
                    "(the file ends first)" if length <= RECORD_LIMIT_BYTES else "(damaged)"
                )
                return
            body = self.f.read(length)
            self.offset = start + _FRAME.size + length
            if opcode == Opcode.FOOTER:
                magic = self.f.read(MAGIC_SIZE)
                if magic != _MAGIC:
                    self.problem = "the footer is not followed by the closing magic"
                    return
                self.footer_end = self.offset + MAGIC_SIZE
            yield start, opcode, body


def _parse(opcode: int, body: bytes) -> Any:
    stream = ReadDataStream(io.BytesIO(body))
    if opcode == Opcode.CHUNK:
        return Chunk.read(stream)
    if opcode == Opcode.MESSAGE:
        return Message.read(stream, len(body))
    if opcode == Opcode.SCHEMA:
        return Schema.read(stream)
    if opcode == Opcode.CHANNEL:
        return Channel.read(stream)
    if opcode == Opcode.FOOTER:
        return Footer.read(stream)
    return None  # header, indexes, statistics, metadata: nothing a session is read from


def _unpack_chunk(chunk: Chunk) -> list[Any]:
    if chunk.uncompressed_size > RECORD_LIMIT_BYTES:
        raise McapError(f"it claims {chunk.uncompressed_size} bytes uncompressed")
    try:
        return breakup_chunk(chunk, validate_crc=True)
    except zstandard.ZstdError as e:
        raise McapError(f"it does not decompress: {e}") from None


def read(path: str | os.PathLike[str]) -> McapContents:
    """Read every intact chunk of session.mcap, also from a file a crash cut short or one
    damaged inside; what was lost is in the result (`McapContents.damage`).

    Raises DummyarmError when the file is missing, is not MCAP, or has no readable record at all.
    """
    p = Path(path)
    if not p.is_file():
        raise DummyarmError(f"{p} not found: not a capture session")
    factory = DecoderFactory()
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    decoders: dict[int, Any] = {}
    contents = McapContents({}, {}, False, None)
    # Messages whose channel was defined in a lost chunk: the summary section repeats every
    # schema and channel, so they are decoded once the whole file is read. No message of such a
    # channel can come before them, so appending keeps each topic in file order.
    orphans: list[Message] = []

    def take(record: Any) -> None:
        if isinstance(record, Schema):
            schemas[record.id] = record
        elif isinstance(record, Channel):
            channels[record.id] = record
        elif isinstance(record, Message):
            if record.channel_id not in channels:
                orphans.append(record)
                return
            channel = channels[record.channel_id]
            decoder = decoders.get(record.channel_id)
            if decoder is None:
                decoder = decoders[record.channel_id] = factory.decoder_for(
                    channel.message_encoding, schemas[channel.schema_id]
                )
            contents.topics.setdefault(channel.topic, []).append((record.log_time, decoder(record.data)))

    with open(p, "rb") as f:
        size = os.fstat(f.fileno()).st_size
        if f.read(MAGIC_SIZE) != _MAGIC:
            raise DummyarmError(f"{p} is not a readable MCAP file (it does not start with MCAP's magic)")
        records = _Records(f, size)
        for offset, opcode, body in records:
            try:
                record = _parse(opcode, body)
                inner = _unpack_chunk(record) if isinstance(record, Chunk) else [record]
            except _PARSE_ERRORS as e:
                if opcode == Opcode.CHUNK:
                    start, end = _claimed_times(body)
                    contents.lost_chunks.append(LostChunk(offset, start, end, _reason(e)))
                else:
                    contents.damaged_records += 1
                continue
            for r in inner:
                try:
                    take(r)
                except _PARSE_ERRORS:  # a message of a channel or schema that was lost, or garbled
                    contents.damaged_records += 1
        for m in orphans:
            if m.channel_id not in channels:  # its channel is lost with the chunk, and not summarised
                contents.damaged_records += 1
                continue
            try:
                take(m)
            except _PARSE_ERRORS:
                contents.damaged_records += 1
        contents.problem = records.problem
        contents.complete = records.footer_end is not None
        contents.end_offset = records.footer_end or records.offset
        contents.trailing_bytes = size - records.footer_end if records.footer_end is not None else 0
    if not schemas and not contents.topics:
        raise DummyarmError(f"{p} is not a readable MCAP file ({contents.problem or 'no records'})")
    contents.schemas = {
        c.topic: schemas[c.schema_id].name for c in channels.values() if c.schema_id in schemas
    }
    return contents


def _claimed_times(body: bytes) -> tuple[int, int]:
    """The message time range a chunk's header claims (0, 0 when even that is cut)."""
    try:
        return struct.unpack_from("<QQ", body)
    except struct.error:
        return 0, 0
