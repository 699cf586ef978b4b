"""The FRI reply path, in a process of its own: receive, answer at once, hand the datagram on.

A Python thread cannot promise a 1 ms reply: while another thread of the same process holds the
GIL (capture writing MCAP, rerun logging) a waiting thread gets it back only after the switch
interval, 5 ms by default. So `FriStream` binds the UDP socket and starts this module as a child
process on it (`python -m dummyarm.robot.fri.responder FD`); the child imports only protobuf,
answers every FRIMonitoringMessage as the vendor's client does (see `command_for`), and writes
each datagram with its receive time and verdict to a pipe the parent reads. CLOCK_MONOTONIC is
system-wide, so the child's receive times are on the parent's host clock.

The pipe never stalls the reply: records queue in the child while the parent is slow, and if
more than `MAX_PENDING_RECORDS` wait, further ones are dropped and their number reported.

A commanding client (`dummyarm identify`) hands the child its joint command through a
`CommandSlot`, a few bytes of shared memory: the parent writes whenever it has a new command,
the child reads the latest at each reply, so the reply never waits for the parent. The child
bounds it once more on the wire (`StepBound`): each reply's joint command differs from the
previous one by at most the speed limit times one cycle, so a late host, a stall or a target far
ahead never turns into a step.

Only the controller is answered (`SenderLock`): the address given (`--controller HOST[:PORT]`),
or the sender of the first valid monitoring message. Datagrams from anyone else are never
decoded, answered or handed on as robot data; the parent gets the first one of each sender (to
record it) and then a count per sender every `FOREIGN_REPORT_S`, so a flood costs the parent
nothing (`ForeignSenders`).
"""

from __future__ import annotations

import argparse
import collections
import contextlib
import fcntl
import os
import select
import signal
import socket
import struct
import sys
import time

from dummyarm.robot.fri import fri_pb2
from dummyarm.robot.fri.command import CommandSlot, StepBound
from dummyarm.robot.fri.messages import (
    LBR_COMMAND_MESSAGE_ID,
    LBR_MONITORING_MESSAGE_ID,
    MAX_DATAGRAM_BYTES,
    REJECT_KINDS,
    FriRejected,
    SessionState,
    decode,
)
from dummyarm.robot.fri.senders import ForeignSenders, SenderLock, parse_address

_SEQ_MOD = 1 << 32
COMMANDING = (SessionState.COMMANDING_WAIT, SessionState.COMMANDING_ACTIVE)

# One record per datagram: host receive time (ns), verdict, reply, sender, length; then the bytes.
RECORD_HEADER = struct.Struct("<QBBH4sI")
VERDICT_OK = 0
VERDICT_FOREIGN = len(REJECT_KINDS) + 1  # 1.. are REJECT_KINDS
VERDICT_DROPPED = VERDICT_FOREIGN + 1  # data: number of records dropped (uint32)
VERDICT_READY = VERDICT_DROPPED + 1  # first record: the child is serving the socket
VERDICT_FOREIGN_COUNT = VERDICT_READY + 1  # data: FOREIGN_COUNT (count, first and last receive ns)
# REPLY_LIMITED: sent, with the host's command moved only as far as the speed limit allows
REPLY_NONE, REPLY_SENT, REPLY_FAILED, REPLY_LIMITED = 0, 1, 2, 3
MAX_PENDING_RECORDS = 120_000  # two minutes at 1 kHz while the parent does not read
_PIPE_BYTES = 1 << 20
RT_PRIORITY = 10  # SCHED_FIFO 1..99: above normal tasks, below the kernel's own threads


def command_for(
    monitoring: fri_pb2.FRIMonitoringMessage,
    sequence_counter: int,
    joints_rad: tuple[float, ...] | None = None,
) -> fri_pb2.FRICommandMessage:
    """The reply to `monitoring`: the host's `joints_rad` when it commands, else what a passive client sends.

    Header only while monitoring; in COMMANDING_WAIT/ACTIVE the interpolator's joint positions
    echoed back (zero torque or wrench on top for those command modes), or its Cartesian pose
    for a Cartesian client — so a running robot application is not disturbed (docs/sources.md, FRI).
    A joint-position command from the host replaces the echo in a JOINT_POSITION session only.
    """
    cmd = fri_pb2.FRICommandMessage()
    cmd.header.messageIdentifier = LBR_COMMAND_MESSAGE_ID
    cmd.header.sequenceCounter = sequence_counter % _SEQ_MOD
    cmd.header.reflectedSequenceCounter = monitoring.header.sequenceCounter
    if monitoring.connectionInfo.sessionState not in COMMANDING:
        return cmd
    ipo = monitoring.ipoData
    mode = ipo.clientCommandMode
    if mode == fri_pb2.CARTESIAN_POSE and ipo.HasField("cartesianPose"):
        cmd.commandData.cartesianPose.CopyFrom(ipo.cartesianPose)
        if ipo.HasField("redundancyInformation"):
            cmd.commandData.redundancyInformation.CopyFrom(ipo.redundancyInformation)
        return cmd
    if joints_rad is not None and mode == fri_pb2.JOINT_POSITION:
        cmd.commandData.jointPosition.value.extend(joints_rad)
        return cmd
    joints = monitoring.monitorData.measuredJointPosition
    if ipo.HasField("jointPosition"):
        joints = ipo.jointPosition
    cmd.commandData.jointPosition.value.extend(joints.value)
    if mode == fri_pb2.TORQUE:
        cmd.commandData.jointTorque.value.extend([0.0] * len(joints.value))
    elif mode == fri_pb2.WRENCH:
        cmd.commandData.cartesianWrenchFeedForward.element.extend([0.0] * 6)
    return cmd


class Replier:
    """The client's side of the session counters: when to answer, and with what."""

    def __init__(
        self, command: CommandSlot | None = None, limit_rad_s: tuple[float, ...] | None = None
    ) -> None:
        self.sequence_counter = 0
        self._since_reply = 0
        self.command = command
        self.step_bound = StepBound(limit_rad_s)
        self.limited = False  # the last reply's command was held back by the speed limit

    def reply(self, msg: fri_pb2.FRIMonitoringMessage) -> bytes | None:
        """The reply to send for `msg`, or None: nothing while IDLE, one per receiveMultiplier."""
        self.limited = False
        if not msg.HasField("connectionInfo") or msg.connectionInfo.sessionState == SessionState.IDLE:
            self._since_reply = 0
            self.step_bound.reset()
            return None
        info = msg.connectionInfo
        self._since_reply += 1
        multiplier = max(1, info.receiveMultiplier)
        if self._since_reply < multiplier:
            return None
        self._since_reply = 0
        joints = self.command.read() if self.command is not None else None
        if info.sessionState not in COMMANDING:
            self.step_bound.reset()
        elif joints is not None and msg.ipoData.clientCommandMode == fri_pb2.JOINT_POSITION:
            # The controller's own period, never more than FRI's longest (100 ms) nor less than 1 ms.
            period_ms = min(max(info.sendPeriod, 1), 100) if info.HasField("sendPeriod") else 1
            ipo = msg.ipoData.jointPosition if msg.ipoData.HasField("jointPosition") else None
            start = tuple((ipo or msg.monitorData.measuredJointPosition).value)
            joints, self.limited = self.step_bound.bound(joints, start, period_ms * multiplier / 1000)
        else:  # the echo: where the controller's set point is
            echo = msg.ipoData.jointPosition if msg.ipoData.HasField("jointPosition") else None
            self.step_bound.last = tuple((echo or msg.monitorData.measuredJointPosition).value) or None
        payload = command_for(msg, self.sequence_counter, joints).SerializeToString()
        self.sequence_counter = (self.sequence_counter + 1) % _SEQ_MOD
        return payload


def pack_record(t_ns: int, verdict: int, reply: int, addr: tuple[str, int], data: bytes) -> bytes:
    return RECORD_HEADER.pack(t_ns, verdict, reply, addr[1], socket.inet_aton(addr[0]), len(data)) + data


def unpack_records(buffer: bytearray) -> list[tuple[int, int, int, tuple[str, int], bytes]]:
    """Complete records at the start of `buffer` (removed from it)."""
    records, offset, size = [], 0, RECORD_HEADER.size
    while len(buffer) - offset >= size:
        t_ns, verdict, reply, port, ip, length = RECORD_HEADER.unpack_from(buffer, offset)
        if len(buffer) - offset - size < length:
            break
        data = bytes(buffer[offset + size : offset + size + length])
        records.append((t_ns, verdict, reply, (socket.inet_ntoa(ip), port), data))
        offset += size + length
    del buffer[:offset]
    return records


def real_time_priority() -> bool:
    """Ask for a low real-time priority, as FRI clients are meant to run; True if granted.

    Needs CAP_SYS_NICE or an rtprio limit (/etc/security/limits.conf); without either the
    process keeps the normal scheduler. The loop sleeps in select(), so it cannot starve others.
    """
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(RT_PRIORITY))
    except (OSError, AttributeError):
        return False
    return True


def serve(
    sock: socket.socket,
    out_fd: int,
    lock: SenderLock,
    parent_pid: int,
    command: CommandSlot | None = None,
    limit_rad_s: tuple[float, ...] | None = None,
) -> None:
    """Answer the controller and forward datagrams until the parent goes away."""
    replier = Replier(command, limit_rad_s)
    foreign = ForeignSenders()
    ready = pack_record(time.monotonic_ns(), VERDICT_READY, int(real_time_priority()), ("0.0.0.0", 0), b"")
    pending = collections.deque([ready])
    dropped = 0
    os.set_blocking(out_fd, False)
    with contextlib.suppress(OSError):  # a larger pipe rides out longer parent stalls
        fcntl.fcntl(out_fd, fcntl.F_SETPIPE_SZ, _PIPE_BYTES)
    while True:
        readable, writable, _ = select.select([sock], [out_fd] if pending else [], [], 0.2)
        if not readable and not writable and os.getppid() != parent_pid:
            return  # orphaned: the parent died without closing us
        if readable:
            data, addr = sock.recvfrom(MAX_DATAGRAM_BYTES + 1)
            t_ns = time.monotonic_ns()
            record = None
            if not lock.admits(addr):  # before decoding: a flood from elsewhere costs one lookup each
                if foreign.note(addr, t_ns):
                    record = pack_record(t_ns, VERDICT_FOREIGN, REPLY_NONE, addr, data)
            else:
                verdict, reply = VERDICT_OK, REPLY_NONE
                try:
                    msg = decode(data, fri_pb2.FRIMonitoringMessage, LBR_MONITORING_MESSAGE_ID)
                except FriRejected as e:
                    verdict = REJECT_KINDS.index(e.kind) + 1
                else:
                    if not lock.locked:
                        lock.lock(addr)
                    payload = replier.reply(msg)
                    if payload is not None:
                        try:
                            sock.sendto(payload, addr)
                            reply = REPLY_LIMITED if replier.limited else REPLY_SENT
                        except OSError:
                            reply = REPLY_FAILED
                record = pack_record(t_ns, verdict, reply, addr, data)
            if record is not None:
                if len(pending) < MAX_PENDING_RECORDS:
                    pending.append(record)
                else:
                    dropped += 1
            for sender, count in foreign.due(t_ns):
                pending.append(pack_record(t_ns, VERDICT_FOREIGN_COUNT, REPLY_NONE, sender, count))
        if dropped and len(pending) < MAX_PENDING_RECORDS:
            note = dropped.to_bytes(4, "little")
            pending.append(
                pack_record(time.monotonic_ns(), VERDICT_DROPPED, REPLY_NONE, ("0.0.0.0", 0), note)
            )
            dropped = 0
        while pending:
            try:
                os.write(out_fd, pending[0])  # under PIPE_BUF: all or nothing
            except BlockingIOError:
                break
            except BrokenPipeError:
                return
            pending.popleft()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="FRI reply path (started by dummyarm's FriStream)")
    parser.add_argument("fd", type=int, help="bound UDP socket inherited from the parent")
    parser.add_argument("--controller", default=None, metavar="HOST[:PORT]", help="answer only this sender")
    parser.add_argument(
        "--speed-limit-rad-s", default=None, help="7 comma-separated joint limits for the command"
    )
    parser.add_argument("--parent-pid", type=int, required=True)
    parser.add_argument("--command-fd", type=int, default=None, help="the host's CommandSlot (memfd)")
    args = parser.parse_args(argv)
    # Ctrl-C in the terminal reaches the whole process group: the parent decides when the reply
    # path ends (it terminates us on close), so a capture finishing cleanly keeps answering.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    sock = socket.socket(fileno=args.fd)
    sock.setblocking(True)  # select() says when; the parent's copy may have been non-blocking
    command = None if args.command_fd is None else CommandSlot(args.command_fd)
    lock = SenderLock(*parse_address(args.controller)) if args.controller else SenderLock()
    limit = None
    if args.speed_limit_rad_s:
        limit = tuple(float(v) for v in args.speed_limit_rad_s.split(","))
    serve(sock, sys.stdout.fileno(), lock, args.parent_pid, command, limit)
    return 0


if __name__ == "__main__":
    sys.exit(main())
