"""What one FRI cycle costs in Python, step by step, against the numpy kernels the host had before.

In a twin identification every 10 ms FRI message passes through one process: the twin's
controller builds and sends it, the host decodes it into a TCP pose (FK), the capture writes its
joint states, wrench (a Jacobian) and /tf, identify's commander solves its IK (FK and Jacobians
again), and the twin reads the reply. Those threads share one GIL, so the Python time per message
is what bounds the lock-step's speed. This bench times each of those steps on the same message,
and the kinematics kernels beside their numpy predecessors (the 4x4 chain of Rodrigues rotations,
scipy's Rotation for the wrench's axes and the IK's pose error), taken in turns in this process
so the load falls on both alike; their outputs are compared first.

    python tests/bench/fri_cycle_bench.py [--seconds S]
"""

from __future__ import annotations

import argparse
import functools
import socket
import statistics
import time
from collections.abc import Callable

import numpy as np
from dummyarm.capture.lab_topics import LabTopics, _rotation_matrix
from dummyarm.capture.urdf import robot_transforms
from dummyarm.robot import kinematics as k
from dummyarm.robot.fri import fri_pb2
from dummyarm.robot.fri.controller_wire import JointState, monitoring_message
from dummyarm.robot.fri.decoder import FriPoseDecoder
from dummyarm.robot.fri.messages import LBR_MONITORING_MESSAGE_ID, decode
from dummyarm.robot.fri.responder import Replier
from scipy.spatial.transform import Rotation

Q = np.array([0.2, 0.6, -0.1, -1.3, 0.3, 0.9, -0.2])
TAU_EXT = np.array([0.5, -3.0, 0.2, 2.0, -0.1, 0.4, 0.05])

# ---- the numpy kernels as dummyarm.robot.kinematics had them (the baseline) ----


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


_K = np.array([_skew(a) for a in k.JOINT_AXES])
_K2 = _K @ _K


def _numpy_rotations(q: np.ndarray) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    if q.shape != (k.N_JOINTS,) or not np.all(np.isfinite(q)):
        raise ValueError("bad joints")
    q = q[:, None, None]
    return np.eye(3) + np.sin(q) * _K + (1.0 - np.cos(q)) * _K2


def numpy_tcp_pose(q: np.ndarray, tcp: k.TcpTransform) -> np.ndarray:
    local = np.zeros((k.N_JOINTS + 1, 4, 4))
    local[:, 3, 3] = 1.0
    local[: k.N_JOINTS, :3, :3] = _numpy_rotations(q)
    local[: k.N_JOINTS, :3, 3] = k.JOINT_ORIGINS_M
    local[k.N_JOINTS, :3, :3] = np.eye(3)
    local[k.N_JOINTS, :3, 3] = k.FLANGE_FROM_A7_M
    return functools.reduce(np.matmul, local) @ tcp.matrix


def numpy_jacobian(q: np.ndarray, tcp: k.TcpTransform) -> np.ndarray:
    rotations = _numpy_rotations(q)
    frames = np.zeros((k.N_JOINTS + 1, 4, 4))
    frames[:, 3, 3] = 1.0
    rotation, position = np.eye(3), np.zeros(3)
    for i in range(k.N_JOINTS):
        position = position + rotation @ k.JOINT_ORIGINS_M[i]
        rotation = rotation @ rotations[i]
        frames[i, :3, :3], frames[i, :3, 3] = rotation, position
    frames[k.N_JOINTS, :3, :3] = rotation
    frames[k.N_JOINTS, :3, 3] = position + rotation @ k.FLANGE_FROM_A7_M
    p_tcp = (frames[k.N_JOINTS] @ tcp.matrix)[:3, 3]
    axis = np.einsum("ijk,ik->ij", frames[: k.N_JOINTS, :3, :3], k.JOINT_AXES)
    arm = p_tcp - frames[: k.N_JOINTS, :3, 3]
    jac = np.empty((6, k.N_JOINTS))
    jac[:3] = (axis[:, [1, 2, 0]] * arm[:, [2, 0, 1]] - axis[:, [2, 0, 1]] * arm[:, [1, 2, 0]]).T
    jac[3:] = axis.T
    return jac


def scipy_wrench_axes(w: np.ndarray, quaternion_wxyz: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    to_tcp = Rotation.from_quat(quaternion_wxyz, scalar_first=True).inv()
    return to_tcp.apply(w[:3]), to_tcp.apply(w[3:])


# ---- timing ----


def _per_call_us(fn: Callable[[], object], seconds: float) -> float:
    calls, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        for _ in range(50):
            fn()
        calls += 50
    return (time.perf_counter() - start) / calls * 1e6


def paired(old: Callable[[], object], new: Callable[[], object], seconds: float, rounds: int = 5):
    """Median µs per call of each, timed in alternating slices of `seconds / rounds`."""
    olds, news = [], []
    for _ in range(rounds):
        olds.append(_per_call_us(old, seconds / rounds / 2))
        news.append(_per_call_us(new, seconds / rounds / 2))
    return statistics.median(olds), statistics.median(news)


def _message() -> tuple[fri_pb2.FRIMonitoringMessage, bytes]:
    js = JointState(position_rad=Q, torque_nm=np.zeros(7), external_torque_nm=TAU_EXT, timestamp_ns=10**9)
    msg, _ = monitoring_message(
        js, time.time_ns, (1, 0, fri_pb2.COMMANDING_ACTIVE, fri_pb2.EXCELLENT), (10, 1, 1)
    )
    return msg, msg.SerializeToString()


def check_equal() -> float:
    """Largest difference of the kernels from their baseline over random poses (must be ~1e-15)."""
    rng = np.random.default_rng(3)
    tcp = k.TcpTransform(offset_m=(0.01, -0.02, 0.15), quaternion_wxyz=(np.cos(0.3), 0.0, np.sin(0.3), 0.0))
    worst = 0.0
    for q in rng.uniform(-1, 1, (200, 7)) * k.JOINT_LIMITS_RAD:
        worst = max(worst, float(np.abs(k.tcp_pose(q, tcp) - numpy_tcp_pose(q, tcp)).max()))
        worst = max(worst, float(np.abs(k.jacobian(q, tcp) - numpy_jacobian(q, tcp)).max()))
        turn = k.tcp_pose(q)[:3, :3] @ k.tcp_pose(q[::-1])[:3, :3].T
        worst = max(
            worst, float(np.abs(k.rotation_vector(turn) - Rotation.from_matrix(turn).as_rotvec()).max())
        )
    return worst


def main(seconds: float) -> None:
    tcp = k.TcpTransform()
    msg, data = _message()
    decoder = FriPoseDecoder(tcp)
    sample = decoder.sample(msg, 0)
    lab = LabTopics.__new__(LabTopics)  # its wrench alone: no session file behind it
    lab.tcp = tcp
    w = np.linalg.lstsq(k.jacobian(Q, tcp).T, TAU_EXT, rcond=None)[0]
    turn = k.tcp_pose(Q + 0.01)[:3, :3] @ k.tcp_pose(Q)[:3, :3].T  # one IK iteration's pose error
    worst = check_equal()
    print(f"Kernels against their numpy baseline over 200 random poses: largest difference {worst:.1e}")
    assert worst < 1e-12, worst
    print()
    print(f"Paired, alternating in this process ({seconds:.1f} s per row); µs per call, medians of 5 slices")
    print("| kernel (per FRI message) | numpy baseline µs | now µs | speed-up |")
    print("|---|---|---|---|")
    pairs = [
        ("TCP pose (FK)", lambda: numpy_tcp_pose(Q, tcp), lambda: k.tcp_pose(Q, tcp)),
        ("geometric Jacobian at the TCP", lambda: numpy_jacobian(Q, tcp), lambda: k.jacobian(Q, tcp)),
        (
            "wrench into the TCP's axes",
            lambda: scipy_wrench_axes(w, sample.quaternion_wxyz),
            lambda: w.reshape(2, 3) @ _rotation_matrix(sample.quaternion_wxyz),
        ),
        (
            "IK pose error's rotation vector",
            lambda: Rotation.from_matrix(turn).as_rotvec(),
            lambda: k.rotation_vector(turn),
        ),
    ]
    for name, old, new in pairs:
        t_old, t_new = paired(old, new, seconds)
        print(f"| {name} | {t_old:.1f} | {t_new:.1f} | {t_old / t_new:.1f} × |")
    print()
    js = JointState(position_rad=Q, torque_nm=np.zeros(7), external_torque_nm=TAU_EXT, timestamp_ns=10**9)
    counters, cycle = (1, 0, fri_pb2.COMMANDING_ACTIVE, fri_pb2.EXCELLENT), (10, 1, 1)
    sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sink.bind(("127.0.0.1", 0))
    sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    replier = Replier()

    def udp_round() -> None:
        sender.sendto(data, sink.getsockname())
        sink.recv(2048)

    steps = [
        ("protobuf parse (baseline)", lambda: fri_pb2.FRIMonitoringMessage.FromString(data)),
        (
            "twin: monitoring message built and encoded",
            lambda: monitoring_message(js, time.time_ns, counters, cycle)[0].SerializeToString(),
        ),
        ("loopback UDP send + receive", udp_round),
        (
            "host: checked decode",
            lambda: decode(data, fri_pb2.FRIMonitoringMessage, LBR_MONITORING_MESSAGE_ID),
        ),
        ("host: TCP pose sample (FK, quaternion, checks)", lambda: decoder.sample(msg, 0)),
        ("host: reply built and encoded", lambda: replier.reply(msg)),
        ("capture: wrench at the TCP (Jacobian, lstsq)", lambda: lab.wrench_at_tcp(sample)),
        ("capture: robot /tf (seven transforms)", lambda: robot_transforms(0, Q)),
    ]
    print(f"One {len(data)}-byte monitoring message's steps, this process")
    print("| step | µs per message | × protobuf parse |")
    print("|---|---|---|")
    base = None
    for name, fn in steps:
        us = _per_call_us(fn, seconds / 2)
        base = base or us
        print(f"| {name} | {us:.1f} | {us / base:.1f} |")
    sink.close()
    sender.close()


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=2.0, help="time per row (s)")
    main(parser.parse_args().seconds)
