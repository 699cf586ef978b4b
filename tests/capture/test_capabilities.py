"""What a stream can do is declared on its base class; the capture asks the declaration."""

from __future__ import annotations

import pytest
from dummyarm import params as hw
from dummyarm.capture.decoders import describe_robot, robot_decoder
from dummyarm.dummy.link import DummyLink
from dummyarm.dummy.links.serial import SerialDummyLink
from dummyarm.dummy.protocol import Sample, encode
from dummyarm.errors import DummyarmError
from dummyarm.robot.can.frames import CanPoseDecoder
from dummyarm.robot.fri.decoder import FriPoseDecoder
from dummyarm.robot.kinematics import TcpTransform
from dummyarm.robot.stream import RobotSample, RobotStream
from dummyarm.session import calibration as applied_calibration

from tests.support.file_dummy_link import FileDummyLink


@pytest.fixture
def file_link(tmp_path):
    path = tmp_path / "raw.bin"
    path.write_bytes(b"".join(encode(Sample(10_000 * i, (512,) * 6, 10, 0), i) for i in range(3)))
    with FileDummyLink(path) as link:
        yield link


def test_the_base_declares_every_capability_off_and_the_serial_link_turns_them_on():
    assert not DummyLink.supports_ping and not DummyLink.supports_stored_calibration
    assert DummyLink.info is None and RobotStream.decoder is None
    assert SerialDummyLink.supports_ping and SerialDummyLink.supports_stored_calibration


def test_a_link_without_ping_or_stored_calibration_says_so_in_one_line(file_link):
    assert [s.seq for s in file_link] == [0, 1, 2]
    with pytest.raises(DummyarmError, match="FileDummyLink cannot ping the dummy"):
        file_link.ping()
    with pytest.raises(DummyarmError, match="cannot read the dummy's stored calibration"):
        file_link.read_calibration()
    # The capture falls back to the nominal table without asking the device.
    assert applied_calibration.for_link(file_link, hw.load()).source == "nominal"


@pytest.mark.parametrize(
    "decoder",
    [
        FriPoseDecoder(TcpTransform((0.0, 0.0, 0.2), (1.0, 0.0, 0.0, 0.0)), use_measured_cartesian_pose=True),
        CanPoseDecoder("piper", euler_seq="zyx"),
    ],
    ids=["fri", "can"],
)
def test_a_decoder_describes_itself_well_enough_to_be_rebuilt(decoder):
    description = decoder.describe()
    rebuilt = robot_decoder(description).__self__
    assert type(rebuilt) is type(decoder) and rebuilt.describe() == description


class _Decoded(RobotStream):
    """A robot stream that delivers poses already decoded: nothing for replay to re-decode."""

    def _recv_internal(self, timeout: float | None) -> RobotSample | None:
        return None


def test_a_stream_without_a_decoder_is_described_as_such():
    assert describe_robot(_Decoded()) == {"kind": None}
