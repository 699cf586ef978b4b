"""session.mcap: the ROS 2-profile MCAP a capture writes, and the tolerant reader that loads it.

The writer closes a chunk on every `flush()` (the capture calls it at least once a second), so a
process killed with SIGKILL leaves a file whose complete chunks all read back; only the chunk in
progress is lost. Times: MCAP log_time is the host receive time on the UNIX epoch,
`t_host_ns + host_to_unix_ns`, so Foxglove and `ros2 bag play` show wall-clock dates while the
host's monotonic time stays recoverable exactly (the offset is in meta.json and the file's
`dummyarm` metadata record).
"""

from __future__ import annotations

import contextlib
import os
import struct
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import zstandard
from mcap.exceptions import McapError
from mcap.records import Channel, Chunk, Message, Schema
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap.writer import CompressionType
from mcap_ros2.decoder import DecoderFactory
from mcap_ros2.writer import Writer as Ros2Writer

from dummyarm.errors import DummyarmError
from dummyarm.session import msgs

# A chunk is closed by the periodic flush long before it reaches this size at bench rates.
_CHUNK_BYTES = 4 * 1024 * 1024
# No record of a session comes near this; a larger length field is damage, not data, and must
# not make the reader allocate it.
_RECORD_LIMIT_BYTES = 64 * 1024 * 1024


class McapSessionWriter:
    """Writes raw units and decoded channels to session.mcap; every write may raise OSError."""

    def __init__(self, path: str | os.PathLike[str], host_to_unix_ns: int) -> None:
        self.path = Path(path)
        self.host_to_unix_ns = host_to_unix_ns
        self._file = open(self.path, "wb")  # noqa: SIM115 - closed in close()
        self._writer = Ros2Writer(self._file, chunk_size=_CHUNK_BYTES, compression=CompressionType.ZSTD)
        self._schemas = {
            name: self._writer.register_msgdef(name, text)
            for name, text in (msgs.UINT8_MULTI_ARRAY, msgs.JOINT_STATE, msgs.POSE_STAMPED, msgs.TF_MESSAGE)
        }
        self.messages = 0

    def write(self, topic: str, datatype: str, message: dict, t_host_ns: int) -> None:
        self._writer.write_message(
            topic,
            self._schemas[datatype],
            message,
            log_time=t_host_ns + self.host_to_unix_ns,
            sequence=self.messages,
        )
        self.messages += 1

    def raw(self, source: str, data: bytes, t_host_ns: int) -> None:
        self.write(
            msgs.RAW_TOPICS[source], msgs.UINT8_MULTI_ARRAY[0], msgs.raw_message(source, data), t_host_ns
        )

    def flush(self) -> None:
        """Close the chunk in progress and hand everything to the OS (survives SIGKILL, not power loss)."""
        # mcap_ros2's Writer does not expose the underlying writer's flush(); it is the one
        # way to end a chunk on demand, which crash safety needs.
        self._writer._writer.flush()

    def close(self, metadata: dict[str, str] | None = None) -> None:
        """Write the summary and footer (the file is then indexed), fsync and close."""
        try:
            if metadata:
                self._writer.add_metadata("dummyarm", metadata)
            self._writer.finish()
            self._file.flush()
            os.fsync(self._file.fileno())
        finally:
            self._file.close()

    def abandon(self) -> None:
        """Close the file after a failed write, keeping the chunks already on disk."""
        # What fails to flush here is the part the disk refused.
        with contextlib.suppress(OSError):
            self._file.close()


@dataclass
class McapContents:
    """Decoded messages by topic, as (log_time_ns, message) pairs, and how the file ended."""

    topics: dict[str, list[tuple[int, Any]]]
    schemas: dict[str, str]  # topic -> datatype
    complete: bool  # the file has its footer (the capture finished it)
    problem: str | None  # why reading stopped early, when it did


def read(path: str | os.PathLike[str]) -> McapContents:
    """Read every complete chunk of session.mcap, also from a file a crash cut short.

    Raises DummyarmError when the file is missing, is not MCAP, or has no readable chunk at all.
    """
    p = Path(path)
    if not p.is_file():
        raise DummyarmError(f"{p} not found: not a capture session")
    factory = DecoderFactory()
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    decoders: dict[int, Any] = {}
    topics: dict[str, list[tuple[int, Any]]] = {}
    complete = False
    problem = None

    def on_message(m: Message) -> None:
        channel = channels[m.channel_id]
        decoder = decoders.get(m.channel_id)
        if decoder is None:
            decoder = decoders[m.channel_id] = factory.decoder_for(
                channel.message_encoding, schemas[channel.schema_id]
            )
        topics.setdefault(channel.topic, []).append((m.log_time, decoder(m.data)))

    with open(p, "rb") as f:
        try:
            for record in _records(f):
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message):
                    on_message(record)
                elif type(record).__name__ == "Footer":
                    complete = True
        except (McapError, EOFError, ValueError, KeyError, IndexError, struct.error) as e:
            problem = f"{type(e).__name__}: {e}" if str(e) else type(e).__name__
            if not schemas and not topics:
                raise DummyarmError(f"{p} is not a readable MCAP file ({problem})") from None
    if not complete and problem is None:
        problem = "the file ends without its footer"
    return McapContents(
        topics, {c.topic: schemas[c.schema_id].name for c in channels.values()}, complete, problem
    )


class _Clamped:
    """A file whose read(n) never asks for more than is left, so a damaged length field cannot
    make the reader allocate gigabytes before it finds the end of the file."""

    def __init__(self, f: Any) -> None:
        self._f = f
        self._left = os.fstat(f.fileno()).st_size - f.tell()

    def read(self, n: int = -1) -> bytes:
        data = self._f.read(self._left if n < 0 else min(n, self._left))
        self._left -= len(data)
        return data


def _records(f: Any) -> Iterator[Any]:
    # The stream reader validates CRCs; chunks are unpacked here so that one damaged chunk at
    # the end (the one a crash cut) ends the read instead of hiding the ones before it.
    reader = StreamReader(
        _Clamped(f), skip_magic=False, emit_chunks=True, record_size_limit=_RECORD_LIMIT_BYTES
    )
    for record in reader.records:
        if isinstance(record, Chunk):
            if record.uncompressed_size > _RECORD_LIMIT_BYTES:
                raise McapError(f"a chunk claims {record.uncompressed_size} bytes uncompressed")
            try:
                yield from breakup_chunk(record, validate_crc=True)
            except zstandard.ZstdError as e:
                raise McapError(f"a chunk does not decompress: {e}") from None
        else:
            yield record
