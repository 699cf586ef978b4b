"""Reading session.mcap back, whatever happened to it since: cut short, damaged inside, or with
bytes after its end.

Records are framed here (opcode, length, body) and parsed by mcap's own record classes, so one
damaged record costs that record and no more: a chunk whose CRC or compression fails is skipped
by its length and reading goes on with the next (its messages are lost, and said to be). A
chunk whose length field itself is damaged (beyond the file, or beyond any record a session
writes) is skipped to the next chunk the summary section's index names, when the file has its
footer. A crash leaves a file without its footer: every complete chunk reads, and the missing
end is reported. Bytes after the footer's closing magic (a copy that went wrong, a disk image's
padding) are counted without being read. What stops the read is damaged framing with no index
to resume from.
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
from mcap.records import Channel, Chunk, ChunkIndex, Footer, Message, Schema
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
    """Decoded messages by topic, as (receive time ns on the UNIX epoch, message) pairs (the
    publish_time: `session.mcapfile`'s note on times), and how the file ended."""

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
    """(offset, opcode, body) of each record of a file in turn; `problem` says why it stopped,
    `skipped` where damaged framing was passed over (offset, why) by the summary's index."""

    def __init__(self, f: Any, size: int) -> None:
        self.f, self.size = f, size
        self.offset = MAGIC_SIZE
        self.problem: str | None = None
        self.footer_end: int | None = None
        self.skipped: list[tuple[int, str]] = []
        self._resume_at: list[int] | None = None  # chunk offsets from the summary, read on demand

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
                resume = next((o for o in self.resume_offsets() if o > start), None)
                if resume is None:
                    self.problem = f"the record at byte {start} claims {length} bytes " + (
                        "(the file ends first)" if length <= RECORD_LIMIT_BYTES else "(damaged)"
                    )
                    return
                self.skipped.append((start, f"its length field claims {length} bytes"))
                self.offset = resume
                self.f.seek(resume)
                continue
            body = self.f.read(length)
            self.offset = start + _FRAME.size + length
            if opcode == Opcode.FOOTER:
                magic = self.f.read(MAGIC_SIZE)
                if magic != _MAGIC:
                    self.problem = "the footer is not followed by the closing magic"
                    return
                self.footer_end = self.offset + MAGIC_SIZE
            yield start, opcode, body

    def resume_offsets(self) -> list[int]:
        """Where the chunks and the summary section start, by the footer's summary (none when
        the file has no intact footer at its very end: cut short, or with bytes after it)."""
        if self._resume_at is None:
            here = self.f.tell()
            try:
                self._resume_at = _summary_offsets(self.f, self.size)
            except _PARSE_ERRORS:
                self._resume_at = []
            self.f.seek(here)
        return self._resume_at


def _summary_offsets(f: Any, size: int) -> list[int]:
    footer_len = _FRAME.size + 20  # summary_start:u64 | summary_offset_start:u64 | summary_crc:u32
    if size < MAGIC_SIZE * 2 + footer_len:
        return []
    f.seek(size - MAGIC_SIZE - footer_len)
    tail = f.read(footer_len + MAGIC_SIZE)
    opcode, _ = _FRAME.unpack_from(tail)
    if opcode != Opcode.FOOTER or tail[-MAGIC_SIZE:] != _MAGIC:
        return []
    footer = Footer.read(ReadDataStream(io.BytesIO(tail[_FRAME.size : footer_len])))
    end = size - MAGIC_SIZE - footer_len
    if not MAGIC_SIZE < footer.summary_start < end:
        return []
    f.seek(footer.summary_start)
    summary = f.read(end - footer.summary_start)
    offsets, at = [footer.summary_start], 0
    while at + _FRAME.size <= len(summary):
        opcode, length = _FRAME.unpack_from(summary, at)
        if opcode == Opcode.CHUNK_INDEX:
            body = summary[at + _FRAME.size : at + _FRAME.size + length]
            offsets.append(ChunkIndex.read(ReadDataStream(io.BytesIO(body))).chunk_start_offset)
        at += _FRAME.size + length
    return sorted(o for o in offsets if MAGIC_SIZE <= o < end)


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
            contents.topics.setdefault(channel.topic, []).append((record.publish_time, decoder(record.data)))

    with open(p, "rb") as f:
        size = os.fstat(f.fileno()).st_size
        if f.read(MAGIC_SIZE) != _MAGIC:
            raise DummyarmError(f"{p} is not a readable MCAP file (it does not start with MCAP's magic)")
        records = _Records(f, size)
        chunks_seen: set[int] = set()
        for offset, opcode, body in records:
            if opcode == Opcode.CHUNK:
                chunks_seen.add(offset)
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
        for offset, why in records.skipped:
            contents.lost_chunks.append(LostChunk(offset, 0, 0, why))
            chunks_seen.add(offset)
        if records.footer_end == size:  # complete, nothing after it: its index says what to expect
            offsets = records.resume_offsets()
            indexed = set(offsets[:-1])  # the last is the summary section's own start
            for offset in sorted(indexed - chunks_seen):
                contents.lost_chunks.append(
                    LostChunk(offset, 0, 0, "the index names a chunk here that did not read as one")
                )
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
