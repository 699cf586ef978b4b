"""session.mcap: the ROS 2-profile MCAP a capture writes (read back by `session.mcapread`).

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
from pathlib import Path

from mcap.writer import CompressionType
from mcap_ros2.writer import Writer as Ros2Writer

from dummyarm.session import msgs

# A chunk is closed by the periodic flush long before it reaches this size at bench rates.
_CHUNK_BYTES = 4 * 1024 * 1024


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

    def metadata(self, name: str, values: dict[str, str]) -> None:
        """A metadata record (MCAP's name -> string map), written where the file now stands."""
        self._writer.add_metadata(name, values)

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
