"""session.mcap: the ROS 2-profile MCAP a capture writes (read back by `session.mcapread`).

The writer closes a chunk on every `flush()` (the capture calls it at least once a second), so a
process killed with SIGKILL leaves a file whose complete chunks all read back; only the chunk in
progress is lost.

Times: a message's **publish_time** is its host receive time on the UNIX epoch,
`t_host_ns + host_to_unix_ns` (the offset is in meta.json and the file's `dummyarm` metadata
record), so the host's monotonic time stays recoverable exactly; header.stamp is the sampling
instant. Its **log_time** is when the recorder wrote it, and the file holds messages in log-time
order, as rosbag2 and `mcap doctor --strict-message-order` require: the streams' samples reach
the writer late by different amounts (the timeline holds a sample until its successor agrees,
the opening hold for about 0.8 s, grasp poses are computed in batches at each flush), so the
writer keeps what arrives between two flushes, sorts it by receive time and writes it with
log_time = max(receive time, the last log_time written). Messages that arrived in order keep
log_time = publish_time; `late` counts those that did not, `late_max_ns` their largest lag.
Files of earlier versions have publish_time = log_time = the receive time, so the reader
returns publish_time for both. `/tf` carries two streams (the robot's links and the dummy's), whose
samples reach the writer with different delays; readers of one topic (rerun's MCAP loader among
them) expect its publish times in order, so there publish_time is the later of the receive time
and the topic's last (no reader takes a receive time from /tf).
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path
from typing import Any

from mcap.well_known import MessageEncoding, Profile, SchemaEncoding
from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter
from mcap_ros2 import __version__ as mcap_ros2_version
from mcap_ros2._dynamic import serialize_dynamic  # the CDR encoder mcap_ros2's own Writer uses

from dummyarm.session import msgs, rosbag

# A chunk is closed by the periodic flush long before it reaches this size at bench rates.
_CHUNK_BYTES = 4 * 1024 * 1024


class McapSessionWriter:
    """Writes raw units and decoded channels to session.mcap; every write may raise OSError."""

    def __init__(self, path: str | os.PathLike[str], host_to_unix_ns: int) -> None:
        self.path = Path(path)
        self.host_to_unix_ns = host_to_unix_ns
        self._file = open(self.path, "wb")  # noqa: SIM115 - closed in close()
        # mcap's own writer, not mcap_ros2's: rosbag2 readers match a channel to metadata.yaml by
        # its `offered_qos_profiles` metadata, which mcap_ros2's Writer cannot set.
        self._writer = McapWriter(self._file, chunk_size=_CHUNK_BYTES, compression=CompressionType.ZSTD)
        self._writer.start(profile=Profile.ROS2, library=f"dummyarm, mcap-ros2-support/{mcap_ros2_version}")
        self._schemas: dict[str, int] = {}
        self._encoders: dict[str, Any] = {}
        for name, text in msgs.ALL_TYPES:
            self._schemas[name] = self._writer.register_schema(name, SchemaEncoding.ROS2, text.encode())
            self._encoders[name] = serialize_dynamic(name, text)[name]
        self._channels: dict[str, int] = {}
        self._last_publish_ns: dict[str, int] = {}
        # (receive time, arrival index, topic, datatype, message) since the last flush
        self._pending: list[tuple[int, int, str, str, dict]] = []
        self._arrived = 0
        self._last_log_ns = 0
        self.messages = 0  # written to the file (closed chunks and the one in progress)
        self.late = 0
        self.late_max_ns = 0
        self.topic_counts: dict[str, int] = {}
        self.topic_types: dict[str, str] = {}
        self.first_log_ns: int | None = None

    def write(self, topic: str, datatype: str, message: dict, t_host_ns: int) -> None:
        """Queue one message received at host time `t_host_ns`; it reaches the file at the next flush."""
        if datatype not in self._schemas:
            raise KeyError(f"no schema registered for {datatype}")
        self._pending.append((t_host_ns + self.host_to_unix_ns, self._arrived, topic, datatype, message))
        self._arrived += 1

    def raw(self, source: str, data: bytes, t_host_ns: int) -> None:
        self.write(
            msgs.RAW_TOPICS[source], msgs.UINT8_MULTI_ARRAY[0], msgs.raw_message(source, data), t_host_ns
        )

    def _write_pending(self) -> None:
        pending, self._pending = self._pending, []
        pending.sort(key=lambda m: (m[0], m[1]))  # receive time; ties in arrival order
        for publish_ns, _, topic, datatype, message in pending:
            if topic in msgs.MERGED_TOPICS:  # two streams on one topic: kept in order per topic
                publish_ns = max(publish_ns, self._last_publish_ns.get(topic, 0))
                self._last_publish_ns[topic] = publish_ns
            log_ns = publish_ns
            if log_ns < self._last_log_ns:
                self.late += 1
                self.late_max_ns = max(self.late_max_ns, self._last_log_ns - log_ns)
                log_ns = self._last_log_ns
            channel = self._channels.get(topic)
            if channel is None:
                channel = self._channels[topic] = self._writer.register_channel(
                    topic,
                    MessageEncoding.CDR,
                    self._schemas[datatype],
                    {"offered_qos_profiles": rosbag.qos_profiles(topic)},
                )
            self._writer.add_message(
                channel,
                log_time=log_ns,
                data=self._encoders[datatype](message),
                publish_time=publish_ns,
                sequence=self.messages,
            )
            self._last_log_ns = log_ns
            if self.first_log_ns is None:
                self.first_log_ns = log_ns
            self.messages += 1
            self.topic_counts[topic] = self.topic_counts.get(topic, 0) + 1
            self.topic_types[topic] = datatype

    @property
    def last_log_ns(self) -> int:
        return self._last_log_ns

    def flush(self) -> None:
        """Close the chunk in progress and hand everything to the OS (survives SIGKILL, not power loss)."""
        self._write_pending()
        self._writer.flush()  # ends the chunk: what crash safety needs

    def metadata(self, name: str, values: dict[str, str]) -> None:
        """A metadata record (MCAP's name -> string map), written where the file now stands."""
        self._writer.add_metadata(name, values)

    def close(self, metadata: dict[str, str] | None = None) -> None:
        """Write the summary and footer (the file is then indexed), fsync and close."""
        try:
            self._write_pending()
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
