"""The files of a session directory, by name."""

MCAP_NAME = "session.mcap"  # the record: every raw unit and decoded channel (`mcapfile`)
META_NAME = "meta.json"  # the devices, configuration, calibration and counters (`meta`)
RRD_NAME = "session.rrd"  # the rerun recording, for viewing only
TRUTH_NAME = "truth.json"  # the twin's true arm, when a twin made the session
METADATA_NAME = "metadata.yaml"  # rosbag2's description of the directory, which makes it a bag (`rosbag`)
