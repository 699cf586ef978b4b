"""An FRI client with a connected UDP socket, as KUKA's client SDK opens one given the controller's IP.

Run as a script (the netns test starts it inside a network namespace): it binds PORT on its own
address, connect()s to the controller's address, so the kernel delivers it nothing but datagrams
from exactly that address and port, and answers as the vendor's joint-position client does
(header only while monitoring; in COMMANDING_WAIT the interpolator's joints; in
COMMANDING_ACTIVE joints that lift the TCP straight up by `--lift-m` over RAMP_S, one
differential-IK step per message). It exits at the IDLE message or after `--timeout-s`, and
writes what it saw as JSON. It prints "listening" once its socket is ready.

    python fri_connected_client.py --bind 192.0.2.2:30200 --controller 192.0.2.1:30200 --out saw.json
"""

from __future__ import annotations

import argparse
import json
import socket
import time

import numpy as np
from dummyarm.robot import kinematics
from dummyarm.robot.fri import fri_pb2
from dummyarm.robot.fri.messages import LBR_COMMAND_MESSAGE_ID, SessionState
from dummyarm.robot.fri.responder import real_time_priority

RAMP_S = 1.0


def _address(text: str) -> tuple[str, int]:
    host, _, port = text.rpartition(":")
    return host, int(port)


def _track(q: np.ndarray, start: np.ndarray, target_m: np.ndarray) -> np.ndarray:
    """One differential-IK step from q towards the TCP at target_m with start's orientation."""
    pose = kinematics.tcp_pose(q)
    r = start[:3, :3] @ pose[:3, :3].T  # the small turn back to start's orientation, world frame
    turn = 0.5 * np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    return q + np.linalg.pinv(kinematics.jacobian(q)) @ np.concatenate([target_m - pose[:3, 3], turn])


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--bind", type=_address, required=True)
    parser.add_argument("--controller", type=_address, help="connect() to it (else answer any sender)")
    parser.add_argument("--out", required=True)
    parser.add_argument("--lift-m", type=float, default=0.0)
    parser.add_argument("--timeout-s", type=float, default=60.0)
    args = parser.parse_args()
    real_time_priority()  # as FRI clients are meant to run (the host's own reply process does)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(args.bind)
    if args.controller is not None:
        sock.connect(args.controller)
    sock.settimeout(0.5)
    print("listening", flush=True)
    saw: dict = {"states": [], "first_joints": None, "last_joints": None, "ipo": None}
    seq = 0
    q_cmd = start = active_since = None
    deadline = time.monotonic() + args.timeout_s
    while time.monotonic() < deadline:
        try:
            data, sender = sock.recvfrom(2048)
        except TimeoutError:
            continue
        except ConnectionRefusedError:  # a reply that met the closed controller: read on to IDLE
            continue
        msg = fri_pb2.FRIMonitoringMessage()
        msg.ParseFromString(data)
        state = msg.connectionInfo.sessionState
        joints = list(msg.monitorData.measuredJointPosition.value)
        saw["states"].append(state)
        saw["first_joints"] = saw["first_joints"] or joints
        saw["last_joints"] = joints
        if state == SessionState.IDLE:
            break
        seq += 1
        cmd = fri_pb2.FRICommandMessage()
        cmd.header.messageIdentifier = LBR_COMMAND_MESSAGE_ID
        cmd.header.sequenceCounter = seq
        cmd.header.reflectedSequenceCounter = msg.header.sequenceCounter
        if state in (SessionState.COMMANDING_WAIT, SessionState.COMMANDING_ACTIVE):
            ipo = np.array(msg.ipoData.jointPosition.value)
            saw["ipo"] = ipo.tolist()
            if state == SessionState.COMMANDING_ACTIVE:
                if q_cmd is None:  # the lift starts from the interpolator's pose
                    q_cmd, start, active_since = ipo, kinematics.tcp_pose(ipo), time.monotonic()
                ramp = min(1.0, (time.monotonic() - active_since) / RAMP_S)
                q_cmd = _track(q_cmd, start, start[:3, 3] + np.array([0.0, 0.0, args.lift_m * ramp]))
                ipo = q_cmd
            cmd.commandData.jointPosition.value.extend(ipo.tolist())
        sock.sendto(cmd.SerializeToString(), sender)
    sock.close()
    with open(args.out, "w", encoding="utf-8") as f:
        json.dump(saw, f)


if __name__ == "__main__":
    main()
