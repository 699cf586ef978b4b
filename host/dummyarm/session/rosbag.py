"""metadata.yaml: what makes a session directory a rosbag2 bag (`ros2 bag info DIR`, rosbags).

rosbag2 opens a directory by its `metadata.yaml`: the storage plugin (mcap), the files, the topics
with their types, QoS and message counts, the start and the duration. Version 5 of that file (the
one ROS 2 Humble writes; later distributions read it too) is written, from what the MCAP writer
has put in the file so far: at each meta.json refresh, so a bag stopped by a crash still lists the
chunks on disk, and at the end.

The document's structure is fixed and holds only names, integers and one string, so it is written
here directly rather than through a YAML library (strings are JSON-quoted: valid YAML scalars).
"""

from __future__ import annotations

import json
from pathlib import Path

from dummyarm.session import msgs
from dummyarm.session.layout import METADATA_NAME
from dummyarm.session.meta import replace_text

VERSION = 5

_FOREVER = "    sec: 9223372036\n    nsec: 854775807"


def qos_profiles(topic: str) -> str:
    """rosbag2's offered_qos_profiles text for `topic` (also each MCAP channel's metadata, by
    which rosbag2 readers match a channel to this file): reliable; transient local if latched."""
    latched = topic in msgs.LATCHED_TOPICS
    return (
        "- history: 3\n  depth: 0\n  reliability: 1\n"
        f"  durability: {1 if latched else 2}\n"
        f"  deadline:\n{_FOREVER}\n  lifespan:\n{_FOREVER}\n  liveliness: 1\n"
        f"  liveliness_lease_duration:\n{_FOREVER}\n  avoid_ros_namespace_conventions: false"
    )


def metadata_text(
    mcap_name: str,
    topic_types: dict[str, str],
    topic_counts: dict[str, int],
    starting_time_ns: int,
    duration_ns: int,
) -> str:
    """The metadata.yaml for one MCAP file holding `topic_counts` messages."""
    total = sum(topic_counts.values())
    lines = [
        "rosbag2_bagfile_information:",
        f"  version: {VERSION}",
        "  storage_identifier: mcap",
        "  duration:",
        f"    nanoseconds: {int(duration_ns)}",
        "  starting_time:",
        f"    nanoseconds_since_epoch: {int(starting_time_ns)}",
        f"  message_count: {total}",
        "  topics_with_message_count:",
    ]
    for topic in sorted(topic_types):
        lines += [
            "    - topic_metadata:",
            f"        name: {json.dumps(topic)}",
            f"        type: {json.dumps(topic_types[topic])}",
            "        serialization_format: cdr",
            f"        offered_qos_profiles: {json.dumps(qos_profiles(topic))}",
            f"      message_count: {topic_counts.get(topic, 0)}",
        ]
    if not topic_types:
        lines[-1] += " []"
    lines += [
        '  compression_format: ""',
        '  compression_mode: ""',
        "  relative_file_paths:",
        f"    - {json.dumps(mcap_name)}",
        "  files:",
        f"    - path: {json.dumps(mcap_name)}",
        "      starting_time:",
        f"        nanoseconds_since_epoch: {int(starting_time_ns)}",
        "      duration:",
        f"        nanoseconds: {int(duration_ns)}",
        f"      message_count: {total}",
    ]
    return "\n".join(lines) + "\n"


def write_metadata(out_dir: Path, text: str, *, durable: bool = True) -> None:
    """Replace DIR/metadata.yaml atomically (temp file, rename): a reader never sees half of it."""
    replace_text(Path(out_dir) / METADATA_NAME, text, durable=durable)
