"""The committed FRI schema and generated code: in sync, with docs/sources.md's FRI tags and wire form."""

import filecmp
import struct
import subprocess
import sys
from pathlib import Path

import pytest
from dummyarm.robot.fri import fri_pb2

ROBOT_DIR = Path(fri_pb2.__file__).parent


def test_committed_fri_pb2_matches_protoc_output(tmp_path):
    protoc = [sys.executable, "-m", "grpc_tools.protoc"]
    subprocess.run([*protoc, f"-I{ROBOT_DIR}", f"--python_out={tmp_path}", "fri.proto"], check=True)
    assert filecmp.cmp(tmp_path / "fri_pb2.py", ROBOT_DIR / "fri_pb2.py", shallow=False), (
        "fri_pb2.py is stale: regenerate it from fri.proto (command in the .proto's header)"
    )


# (message, field name, tag, required) straight from docs/sources.md, FRI.
SOURCE_TAGS = [
    ("FRIMonitoringMessage", "header", 1, True),
    ("FRIMonitoringMessage", "robotInfo", 2, False),
    ("FRIMonitoringMessage", "monitorData", 3, False),
    ("FRIMonitoringMessage", "connectionInfo", 4, False),
    ("FRIMonitoringMessage", "ipoData", 5, False),
    ("FRIMonitoringMessage", "requestedTransformations", 6, False),
    ("FRIMonitoringMessage", "endOfMessageData", 15, False),
    ("FRICommandMessage", "header", 1, True),
    ("FRICommandMessage", "commandData", 2, False),
    ("FRICommandMessage", "endOfMessageData", 15, False),
    ("MessageHeader", "messageIdentifier", 1, True),
    ("MessageHeader", "sequenceCounter", 2, True),
    ("MessageHeader", "reflectedSequenceCounter", 3, True),
    ("RobotInfo", "numberOfJoints", 1, False),
    ("RobotInfo", "safetyState", 2, False),
    ("RobotInfo", "driveState", 5, False),
    ("RobotInfo", "operationMode", 6, False),
    ("RobotInfo", "controlMode", 7, False),
    ("MessageMonitorData", "measuredJointPosition", 1, False),
    ("MessageMonitorData", "measuredTorque", 2, False),
    ("MessageMonitorData", "commandedTorque", 4, False),
    ("MessageMonitorData", "externalTorque", 5, False),
    ("MessageMonitorData", "readIORequest", 8, False),
    ("MessageMonitorData", "measuredCartesianPose", 9, False),
    ("MessageMonitorData", "measuredRedundancyInformation", 10, False),
    ("MessageMonitorData", "timestamp", 15, False),
    ("ConnectionInfo", "sessionState", 1, True),
    ("ConnectionInfo", "quality", 2, True),
    ("ConnectionInfo", "sendPeriod", 3, False),
    ("ConnectionInfo", "receiveMultiplier", 4, False),
    ("MessageIpoData", "jointPosition", 1, False),
    ("MessageIpoData", "cartesianPose", 2, False),
    ("MessageIpoData", "redundancyInformation", 3, False),
    ("MessageIpoData", "clientCommandMode", 10, False),
    ("MessageIpoData", "overlayType", 11, False),
    ("MessageIpoData", "trackingPerformance", 12, False),
    ("MessageCommandData", "jointPosition", 1, False),
    ("MessageCommandData", "cartesianWrenchFeedForward", 2, False),
    ("MessageCommandData", "jointTorque", 3, False),
    ("MessageCommandData", "commandedTransformations", 4, False),
    ("MessageCommandData", "writeIORequest", 5, False),
    ("MessageCommandData", "cartesianPose", 6, False),
    ("MessageCommandData", "redundancyInformation", 7, False),
    ("JointValues", "value", 1, False),
    ("TimeStamp", "sec", 1, True),
    ("TimeStamp", "nanosec", 2, True),
    ("CartesianVector", "element", 1, False),
    ("QuaternionTransformation", "name", 1, True),
    ("QuaternionTransformation", "element", 2, False),
    ("QuaternionTransformation", "timestamp", 3, False),
    ("RedundancyInformation", "strategy", 1, True),
    ("RedundancyInformation", "value", 2, True),
    ("MessageEndOf", "messageLength", 1, False),
    ("MessageEndOf", "messageChecksum", 2, False),
    ("Checksum", "crc32", 1, False),
    ("FriIOValue", "name", 1, True),
    ("FriIOValue", "type", 2, True),
    ("FriIOValue", "direction", 3, True),
    ("FriIOValue", "digitalValue", 4, False),
    ("FriIOValue", "analogValue", 5, False),
]


@pytest.mark.parametrize(("message", "field", "tag", "required"), SOURCE_TAGS)
def test_field_tags_as_in_facts(message, field, tag, required):
    descriptor = getattr(fri_pb2, message).DESCRIPTOR.fields_by_name[field]
    assert descriptor.number == tag
    assert descriptor.is_required == required
    if descriptor.is_repeated and descriptor.type == descriptor.TYPE_DOUBLE:
        assert not descriptor.is_packed


def test_enum_values_as_in_facts():
    assert dict(fri_pb2.FRISessionState.items()) == {
        "IDLE": 0,
        "MONITORING_WAIT": 1,
        "MONITORING_READY": 2,
        "COMMANDING_WAIT": 3,
        "COMMANDING_ACTIVE": 4,
    }
    assert dict(fri_pb2.FRIConnectionQuality.items()) == {"POOR": 0, "FAIR": 1, "GOOD": 2, "EXCELLENT": 3}
    assert dict(fri_pb2.ClientCommandMode.items()) == {
        "NO_COMMAND_MODE": 0,
        "JOINT_POSITION": 1,
        "WRENCH": 2,
        "TORQUE": 3,
        "CARTESIAN_POSE": 4,
    }
    assert dict(fri_pb2.ControlMode.items()) == {
        "POSITION": 0,
        "CARTESIAN_IMPEDANCE": 1,
        "JOINT_IMPEDANCE": 2,
        "NO_CONTROLMODE": 3,
    }
    assert dict(fri_pb2.SafetyState.items())["SAFETY_STOP_LEVEL_2"] == 3
    assert dict(fri_pb2.OperationMode.items())["AUTOMATIC_MODE"] == 2
    assert dict(fri_pb2.DriveState.items())["ACTIVE"] == 2
    assert dict(fri_pb2.OverlayType.items())["CARTESIAN"] == 2


def test_joint_values_are_unpacked_on_the_wire_as_nanopb_sends_them():
    values = [0.5, -1.0, 2.0, 0.0, 1e-3, -3.25, 7.0]
    wire = fri_pb2.JointValues(value=values).SerializeToString()
    # field 1, wire type 1 (fixed64): tag byte 0x09, then 8 little-endian bytes, seven times
    assert len(wire) == 7 * 9
    for i, v in enumerate(values):
        chunk = wire[9 * i : 9 * (i + 1)]
        assert chunk[0] == 0x09
        assert chunk[1:] == struct.pack("<d", v)
    # and a packed encoding (what proto3 would send) still decodes, as the spec demands
    packed = bytes([0x0A, 56]) + b"".join(struct.pack("<d", v) for v in values)
    assert list(fri_pb2.JointValues.FromString(packed).value) == values


def test_header_encodes_with_the_lbr_command_identifier():
    msg = fri_pb2.FRICommandMessage()
    msg.header.messageIdentifier = 0x34001
    msg.header.sequenceCounter = 5
    msg.header.reflectedSequenceCounter = 9
    # header is field 1, length-delimited: 0x0A len, then 0x08 varint(0x34001) 0x10 05 0x18 09
    assert msg.SerializeToString() == bytes.fromhex("0a08" + "0881800d" + "1005" + "1809")
