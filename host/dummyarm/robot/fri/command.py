"""The host's joint command on its way to the FRI reply process, and the bound it is held to there.

`CommandSlot` is a few bytes of shared memory (a memfd under a sequence lock) that the host
writes whenever it has a new command and the reply process reads at every reply, so the reply
never waits for the host. `StepBound` is the reply's last word on it: each reply's command moves
from the previous one by at most the speed limit times one FRI cycle (docs/robot.md, Commanding).
Standard library only: the reply process imports it.
"""

from __future__ import annotations

import mmap
import os
import struct

N_JOINTS = 7


class CommandSlot:
    """The host's joint-position command in shared memory (a memfd), written by one side, read by the other.

    Layout: sequence (uint64, odd while a write is under way), active flag (uint64), 7 doubles
    (rad). A seqlock: the reader retries when the sequence was odd or changed under it, so it
    never sees half of one command and half of another, and the writer never waits.
    """

    _HEADER = struct.Struct("<QQ")
    _BODY = struct.Struct(f"<{N_JOINTS}d")
    SIZE = _HEADER.size + _BODY.size

    def __init__(self, fd: int | None = None) -> None:
        if fd is None:
            fd = os.memfd_create("dummyarm-fri-command", 0)
            os.ftruncate(fd, self.SIZE)
        self.fd = fd
        self._map = mmap.mmap(fd, self.SIZE)
        self._seq = self._HEADER.unpack_from(self._map, 0)[0]

    def write(self, joints_rad: list[float] | None) -> None:
        """Command these joint positions from the next reply on (None: echo the interpolator again)."""
        self._seq += 1
        struct.pack_into("<Q", self._map, 0, self._seq)  # odd: a write is under way
        if joints_rad is not None:
            self._BODY.pack_into(self._map, self._HEADER.size, *joints_rad)
        struct.pack_into("<Q", self._map, 8, int(joints_rad is not None))
        self._seq += 1
        struct.pack_into("<Q", self._map, 0, self._seq)

    def read(self) -> tuple[float, ...] | None:
        """The latest command, or None when the host commands nothing (or is mid-write 100 times)."""
        for _ in range(100):
            seq, active = self._HEADER.unpack_from(self._map, 0)
            if seq % 2:
                continue
            joints = self._BODY.unpack_from(self._map, self._HEADER.size)
            if self._HEADER.unpack_from(self._map, 0)[0] == seq:
                return joints if active else None
        return None

    def close(self) -> None:
        self._map.close()
        os.close(self.fd)


class StepBound:
    """The host's joint command moved from the last one sent by at most `limit_rad_s` x one cycle.

    The whole step is scaled (every joint by the same factor), so the command keeps its
    joint-space direction and only arrives later. The first command of a commanding stretch
    starts from the interpolator's position, which is where the controller holds the robot.
    """

    def __init__(self, limit_rad_s: tuple[float, ...] | None) -> None:
        self.limit_rad_s = limit_rad_s
        self.last: tuple[float, ...] | None = None

    def reset(self) -> None:
        self.last = None

    def bound(
        self, target: tuple[float, ...], start: tuple[float, ...], cycle_s: float
    ) -> tuple[tuple[float, ...], bool]:
        """The command to send for `target` (and whether it was held back), one cycle after the last."""
        ref = self.last if self.last is not None and len(self.last) == len(target) else start
        if self.limit_rad_s is None or len(ref) != len(target):
            self.last = target
            return target, False
        over = max(abs(t - r) / (v * cycle_s) for t, r, v in zip(target, ref, self.limit_rad_s, strict=True))
        if over <= 1.0:
            self.last = target
            return target, False
        self.last = tuple(r + (t - r) / over for t, r in zip(target, ref, strict=True))
        return self.last, True
