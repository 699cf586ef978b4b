"""Bad FRI datagrams: counted by kind, logged once, never answered, never fatal; fuzzed."""

import logging
import socket

import numpy as np
import pytest
from dummyarm.robot.fri import fri_pb2
from dummyarm.robot.fri.decoder import FriPoseDecoder
from dummyarm.robot.fri.messages import (
    LBR_COMMAND_MESSAGE_ID,
    LBR_MONITORING_MESSAGE_ID,
    MAX_DATAGRAM_BYTES,
    FriRejected,
    decode,
)
from dummyarm.robot.fri.responder import command_for
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.support.robot_helpers import Q0, valid_monitoring, wait_until


def wrong_identifier():
    msg = fri_pb2.FRIMonitoringMessage.FromString(valid_monitoring())
    msg.header.messageIdentifier = LBR_COMMAND_MESSAGE_ID  # a command message sent back at us
    return msg.SerializeToString()


def without_header():
    msg = fri_pb2.FRIMonitoringMessage.FromString(valid_monitoring())
    msg.ClearField("header")
    return msg.SerializePartialToString()


# Each kind of bad datagram, as the client counts it. A datagram cut inside a field does not
# parse (undecodable); one cut at a field boundary parses but lacks required fields (incomplete).
BAD = {
    "undecodable": b"\xff" * 12,
    "incomplete": without_header(),
    "oversized": valid_monitoring() + b"\x00" * MAX_DATAGRAM_BYTES,
    "wrong_identifier": wrong_identifier(),
}
TRUNCATED = valid_monitoring()[:40]


def test_the_bad_samples_are_what_their_names_say():
    for kind, data in [*BAD.items(), ("undecodable", TRUNCATED)]:
        with pytest.raises(FriRejected) as info:
            decode(data, fri_pb2.FRIMonitoringMessage, LBR_MONITORING_MESSAGE_ID)
        assert info.value.kind == kind


def test_bad_datagrams_are_counted_by_kind_logged_once_and_never_answered(fri_client, udp_probe, caplog):
    taps = []
    fri_client.raw_tap = taps.append
    with caplog.at_level(logging.WARNING, logger="dummyarm.robot.fri.client"):
        for _ in range(3):
            for data in BAD.values():
                udp_probe.sendto(data, fri_client.address)
        assert wait_until(lambda: fri_client.stats["datagrams"] == 12)
        with pytest.raises(socket.timeout):
            udp_probe.recvfrom(2048)
    for kind in BAD:
        assert fri_client.stats[f"rejected_{kind}"] == 3
        assert sum(kind in r.getMessage() for r in caplog.records) == 1
    # a valid message afterwards is answered as usual
    udp_probe.sendto(valid_monitoring(seq=77), fri_client.address)
    reply = fri_pb2.FRICommandMessage.FromString(udp_probe.recvfrom(2048)[0])
    assert reply.header.reflectedSequenceCounter == 77
    assert fri_client.recv(1.0) is not None
    # every datagram reached the tap, the bad ones marked
    assert [t.ok for t in taps] == [False] * 12 + [True]
    assert taps[0].data == BAD["undecodable"]


def test_replies_to_a_valid_message_are_what_the_controller_expects():
    mon = fri_pb2.FRIMonitoringMessage.FromString(valid_monitoring(seq=12345))
    cmd = fri_pb2.FRICommandMessage.FromString(command_for(mon, 9).SerializeToString())
    assert cmd.header.messageIdentifier == LBR_COMMAND_MESSAGE_ID
    assert (cmd.header.sequenceCounter, cmd.header.reflectedSequenceCounter) == (9, 12345)
    assert list(cmd.commandData.jointPosition.value) == list(Q0)
    mon.ipoData.clientCommandMode = fri_pb2.TORQUE
    cmd = command_for(mon, 10)
    assert list(cmd.commandData.jointTorque.value) == [0.0] * 7


def _checked(data):
    """Decode as the client does; a decoded message must give a sendable reply and no crash."""
    decoder = FriPoseDecoder()
    try:
        msg = decode(data, fri_pb2.FRIMonitoringMessage, LBR_MONITORING_MESSAGE_ID)
    except FriRejected as e:
        assert e.kind in ("oversized", "undecodable", "incomplete", "wrong_identifier")
        assert decoder.decode(data, 0) is None
        assert decoder.stats[f"rejected_{e.kind}"] == 1
        return
    reply = command_for(msg, 1).SerializeToString()
    assert fri_pb2.FRICommandMessage.FromString(reply).header.messageIdentifier == LBR_COMMAND_MESSAGE_ID
    sample = decoder.sample(msg, 0)
    if sample is not None:
        assert np.all(np.isfinite(sample.position_m))
        assert np.isclose(np.linalg.norm(sample.quaternion_wxyz), 1)
    else:
        assert decoder.stats["no_joints"] + decoder.stats["implausible_joints"] == 1


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=2000))
def test_fuzz_random_datagrams(data):
    _checked(data)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.data())
def test_fuzz_mutated_valid_datagrams(data):
    raw = bytearray(valid_monitoring())
    for _ in range(data.draw(st.integers(1, 6))):
        i = data.draw(st.integers(0, len(raw) - 1))
        op = data.draw(st.sampled_from(["flip", "cut", "insert"]))
        if op == "flip":
            raw[i] ^= data.draw(st.integers(1, 255))
        elif op == "cut":
            del raw[i:]
            if not raw:
                break
        else:
            raw[i:i] = data.draw(st.binary(min_size=1, max_size=8))
    _checked(bytes(raw))


def test_a_storm_of_mutated_datagrams_over_udp_is_all_counted(fri_client, udp_probe):
    rng = np.random.default_rng(3)
    good = valid_monitoring()
    sent = 400
    for _ in range(sent):
        raw = bytearray(good)
        for i in rng.integers(0, len(raw), size=rng.integers(1, 4)):
            raw[i] = rng.integers(0, 256)
        udp_probe.sendto(bytes(raw[: rng.integers(1, len(raw) + 1)]), fri_client.address)
    assert wait_until(lambda: fri_client.stats["datagrams"] == sent)
    while fri_client.recv(0.05) is not None:
        pass
    rejected = sum(v for k, v in fri_client.stats.items() if k.startswith("rejected_"))
    stats = fri_client.stats
    accepted = stats["samples"] + stats["no_joints"] + stats["implausible_joints"]
    assert rejected + accepted == sent
    assert rejected > 0
    udp_probe.sendto(good, fri_client.address)
    assert wait_until(lambda: fri_client.stats["datagrams"] == sent + 1)
