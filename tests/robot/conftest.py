import socket

import pytest
from dummyarm.robot.fri.client import FriStream
from dummyarm.robot.fri.emulator import EmulatedFriController

from tests.support.robot_helpers import MovingArm


@pytest.fixture
def fri_client():
    with FriStream(port=0, host="127.0.0.1", silence_timeout_s=0.2) as client:
        yield client


@pytest.fixture
def controller(fri_client):
    ctl = EmulatedFriController(MovingArm(), client=fri_client.address, send_period_ms=2)
    yield ctl
    ctl.close()


@pytest.fixture
def udp_probe():
    """A plain UDP socket on loopback, to send hand-made datagrams and see what comes back."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.settimeout(0.2)
    yield sock
    sock.close()
