"""FRI message identifiers, size limits and the checked decoding both ends of the link share.

A datagram is accepted only when it parses, carries every proto2 required field and has the
expected `messageIdentifier` (docs/sources.md, FRI); anything else is a `FriRejected` with a kind that
the receiver counts (`oversized`, `undecodable`, `incomplete`, `wrong_identifier`).
"""

from __future__ import annotations

from typing import TypeVar

from google.protobuf.message import DecodeError, Message

from dummyarm.robot.fri import fri_pb2

LBR_MONITORING_MESSAGE_ID = 0x245142
LBR_COMMAND_MESSAGE_ID = 0x34001
# Largest datagram either side accepts: one Ethernet MTU, the vendor SDK's buffer size; an LBR
# monitoring message with every field filled is well under 1 kB.
MAX_DATAGRAM_BYTES = 1500
DEFAULT_PORT = 30200

SessionState = fri_pb2.FRISessionState
Quality = fri_pb2.FRIConnectionQuality

REJECT_KINDS = ("oversized", "undecodable", "incomplete", "wrong_identifier")

M = TypeVar("M", bound=Message)


class FriRejected(Exception):
    """A datagram that is not a valid FRI message of the expected kind."""

    def __init__(self, kind: str, detail: str) -> None:
        super().__init__(f"{kind}: {detail}")
        self.kind = kind
        self.detail = detail


def decode(data: bytes, message_type: type[M], expected_id: int) -> M:
    """Parse `data` as `message_type`, checking size, required fields and identifier."""
    if len(data) > MAX_DATAGRAM_BYTES:
        raise FriRejected("oversized", f"{len(data)} bytes, more than {MAX_DATAGRAM_BYTES}")
    msg = message_type()
    try:
        msg.ParseFromString(data)
    except DecodeError as e:
        raise FriRejected("undecodable", str(e)) from None
    if not msg.IsInitialized():
        missing = ", ".join(msg.FindInitializationErrors()[:4])
        raise FriRejected("incomplete", f"required fields missing: {missing}")
    ident = msg.header.messageIdentifier
    if ident != expected_id:
        raise FriRejected("wrong_identifier", f"identifier 0x{ident:x}, expected 0x{expected_id:x}")
    return msg


def state_name(state: int) -> str:
    return SessionState.Name(state) if state in SessionState.values() else f"UNKNOWN({state})"


def quality_name(quality: int) -> str:
    return Quality.Name(quality) if quality in Quality.values() else f"UNKNOWN({quality})"
