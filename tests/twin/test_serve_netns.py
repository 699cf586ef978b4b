"""`twin serve` is heard by a client whose UDP socket is connected to the controller's address.

KUKA's client SDK, given the controller's IP, connect()s its socket: the kernel then drops every
datagram that does not come from exactly that address and port. The twin's controller sends from
its own FRI port, as a Sunrise controller does. The netns test runs a whole session across a
veth pair between two network namespaces it creates (TEST-NET-1 addresses, RFC 5737): the
controller at 192.0.2.1:30200, the client at 192.0.2.2:30200. It skips where namespaces cannot
be made (no CAP_NET_ADMIN), never under CI.
"""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from dummyarm.robot import kinematics
from dummyarm.robot.fri.emulator import EmulatedFriController, JointState
from dummyarm.robot.fri.messages import SessionState

CLIENT = Path(__file__).resolve().parents[1] / "support" / "fri_connected_client.py"
CONTROLLER, CLIENT_ADDR = "192.0.2.1", "192.0.2.2"
LIFT_M = 0.2  # the client commands the joints that lift the TCP by this much: a ~20 N pull
# the hold's set point follows the command at most this fast: 10x the paper's 2.5 %, so that the
# 3 s session sees the pull (at 2.5 % the set point gets ~6 cm up, less than the forearm's weight)
SPEED_FRACTION = "0.25"


def _ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, timeout=10)


@pytest.fixture
def namespaces():
    tag = f"{os.getpid() % 100000}"
    ctl, cli = f"dummyarm-ctl-{tag}", f"dummyarm-cli-{tag}"
    try:
        _ip("netns", "add", ctl)
    except (OSError, subprocess.CalledProcessError) as e:
        if os.environ.get("CI") == "true":
            raise
        pytest.skip(f"cannot make a network namespace here: {e}")
    try:
        _ip("netns", "add", cli)
        _ip("link", "add", f"dac{tag}", "type", "veth", "peer", "name", f"dal{tag}")
        _ip("link", "set", f"dac{tag}", "netns", ctl)
        _ip("link", "set", f"dal{tag}", "netns", cli)
        for ns, dev, addr in ((ctl, f"dac{tag}", CONTROLLER), (cli, f"dal{tag}", CLIENT_ADDR)):
            _ip("-n", ns, "addr", "add", f"{addr}/24", "dev", dev)
            _ip("-n", ns, "link", "set", dev, "up")
            _ip("-n", ns, "link", "set", "lo", "up")
        yield ctl, cli
    finally:
        for ns in (ctl, cli):  # deleting a namespace deletes its end of the veth pair
            subprocess.run(["ip", "netns", "del", ns], capture_output=True, timeout=10)


def test_a_connected_client_in_another_namespace_runs_a_whole_session(namespaces, tmp_path):
    ctl, cli = namespaces
    out = tmp_path / "saw.json"
    client = subprocess.Popen(
        ["ip", "netns", "exec", cli, sys.executable, str(CLIENT), "--bind", f"{CLIENT_ADDR}:30200",
         "--controller", f"{CONTROLLER}:30200", "--out", str(out), "--lift-m", str(LIFT_M)],
    )  # fmt: skip
    serve = subprocess.run(
        ["ip", "netns", "exec", ctl, sys.executable, "-c", "from dummyarm.cli import main; main()",
         "twin", "serve", "--motion", "hold", "--hold-s", "3", "--fri-period-ms", "10",
         "--fri-local", f"{CONTROLLER}:30200", "--fri-client", f"{CLIENT_ADDR}:30200",
         "--speed-fraction", SPEED_FRACTION],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert serve.returncode == 0, serve.stderr
    assert client.wait(timeout=30) == 0, serve.stdout
    assert f"FRI from {CONTROLLER}:30200 to {CLIENT_ADDR}:30200" in serve.stdout
    assert "FRI session closed: held for 3 s" in serve.stdout
    saw = json.loads(out.read_text(encoding="utf-8"))
    seen = list(dict.fromkeys(saw["states"]))
    assert seen == [
        SessionState.MONITORING_WAIT,
        SessionState.MONITORING_READY,
        SessionState.COMMANDING_WAIT,
        SessionState.COMMANDING_ACTIVE,
        SessionState.IDLE,
    ]
    assert saw["states"].count(SessionState.COMMANDING_ACTIVE) > 200  # ~3 s at 10 ms, no abort
    # The command went through the impedance: the spring pulled the grasp up towards the commanded
    # joints' pose, against the forearm's weight (at 100 N/m it rises part of the way).
    held = kinematics.tcp_pose(np.array(saw["ipo"]))[:3, 3]
    end = kinematics.tcp_pose(np.array(saw["last_joints"]))[:3, 3]
    assert 0.01 < end[2] - held[2] < LIFT_M


def test_a_connected_client_hears_only_a_controller_sending_from_its_fri_port():
    """The negative control on loopback: sending from an ephemeral port reaches no such client."""
    client = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    client.bind(("127.0.0.1", 0))
    client.settimeout(0.3)
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    probe.bind(("127.0.0.2", 0))
    fri_port = probe.getsockname()[1]  # a free port, standing in for 30200
    probe.close()
    client.connect(("127.0.0.2", fri_port))
    heard = {}
    for name, bind in (("ephemeral", ("127.0.0.2", 0)), ("fri port", ("127.0.0.2", fri_port))):
        with EmulatedFriController(
            lambda: JointState([0.0] * 7), client=client.getsockname(), bind=bind
        ) as ctl:
            ctl.open_session()
            ctl.step()
            try:
                heard[name] = len(client.recv(2048)) > 0
            except TimeoutError:
                heard[name] = False
    client.close()
    assert heard == {"ephemeral": False, "fri port": True}
