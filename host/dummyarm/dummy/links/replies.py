"""Commands in flight, by seq: each answer the reader thread sees is matched to its request."""

from __future__ import annotations

import itertools
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TypeVar

from dummyarm.dummy.protocol import Error, ErrorCode, Frame, type_name
from dummyarm.errors import DummyarmError

F = TypeVar("F", bound=Frame)


@dataclass
class Pending:
    done: threading.Event = field(default_factory=threading.Event)
    reply: Frame | None = None
    t_host_ns: int = 0
    # Run by the reader thread when the reply arrives, in order with the samples around it.
    on_reply: Callable[[Frame], None] | None = None


class ReplyMatcher:
    """The seq counter of outgoing commands and the requests still waiting for an answer."""

    def __init__(self) -> None:
        self._pending: dict[int, Pending] = {}
        self._seq = itertools.cycle(range(1, 0x10000))  # 0 is the boot INFO's seq
        self._lock = threading.Lock()

    def next_seq(self) -> int:
        with self._lock:
            return next(self._seq)

    def expect(self, seq: int, on_reply: Callable[[Frame], None] | None = None) -> Pending:
        pending = Pending(on_reply=on_reply)
        with self._lock:
            self._pending[seq] = pending
        return pending

    def forget(self, seq: int) -> None:
        with self._lock:
            self._pending.pop(seq, None)

    def answer(self, seq: int, frame: Frame, t_host_ns: int) -> bool:
        """Hand `frame` to the request with `seq`; False when none waits for it."""
        with self._lock:
            pending = self._pending.pop(seq, None)
        if pending is None:
            return False
        pending.reply, pending.t_host_ns = frame, t_host_ns
        if pending.on_reply is not None:
            pending.on_reply(frame)
        pending.done.set()
        return True

    def fail_all(self) -> None:
        """Wake every waiting request with no reply (the port went away)."""
        with self._lock:
            for pending in self._pending.values():
                pending.done.set()
            self._pending.clear()


def checked(reply: Frame | None, expect: type[F], name: str, port: str) -> F:
    """`reply` as the answer `expect`ed to command `name`, or the one-line reason it is not."""
    if reply is None:
        raise DummyarmError(f"the dummy on {port} was disconnected while waiting for {name}")
    if isinstance(reply, Error):
        code = ErrorCode(reply.code).name if reply.code in ErrorCode._value2member_map_ else reply.code
        raise DummyarmError(f"the dummy refused {name}: {code}")
    if not isinstance(reply, expect):
        raise DummyarmError(f"the dummy answered {name} with {type_name(reply.TYPE)}")
    return reply
