"""The emulated dummy on a pseudo-terminal: the port a host opens like /dev/ttyACM0.

`EmulatedDummy` serves a `dummyarm.dummy.emulator.DummyDevice` on a pty, paced to the wall clock
by its own thread or stepped by a simulation clock, and can be unplugged and replugged like a
USB cable (a stable symlink stands for the udev name).
"""

from __future__ import annotations

import array
import errno
import fcntl
import os
import select
import termios
import threading
import time
import tty
from collections.abc import Callable
from pathlib import Path

from dummyarm.dummy.emulator import RESET_POWER_ON, DummyDevice
from dummyarm.dummy.protocol import Accepted, Deframer, Sample
from dummyarm.errors import DummyarmError

# What the USB bridge and the host's driver hold for a host that is not reading (bytes).
BRIDGE_BUFFER_BYTES = 1 << 18


class EmulatedDummy:
    """Serve a DummyDevice on a pty. `port` is the path a host opens.

    paced=True: a thread samples on the wall clock (`clock` defaults to time since start).
    paced=False: the caller calls `step(t_s)` from its simulation loop; `clock` (seconds since
    power-up, e.g. the simulation's time) also stamps answers to commands such as PING.
    `link` makes `port` a stable symlink that survives `unplug()`/`replug()`, as a udev name does.

    `samples_lost_unplugged` counts the samples the device took while streaming that no host
    could receive: from an `unplug()` until a host speaks on the port after the `replug()`.
    """

    def __init__(
        self,
        device: DummyDevice,
        *,
        paced: bool = True,
        clock: Callable[[], float] | None = None,
        link: str | os.PathLike[str] | None = None,
    ) -> None:
        if not paced and clock is None:
            raise DummyarmError("a stepped emulated dummy needs the simulation clock (clock=...)")
        self.device = device
        self.paced = paced
        self._t_start = time.monotonic()
        self.clock = clock or (lambda: time.monotonic() - self._t_start)
        self.link = Path(link) if link is not None else None
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._wake = threading.Event()  # a command may have moved the next sampling instant
        self._threads: list[threading.Thread] = []
        self._master = self._slave = -1
        self.slave_path = ""
        self.lost_bytes = 0  # bytes the host side did not take in time (see _flush)
        self.samples_lost_unplugged = 0
        # After a replug the line stays dead until the host speaks: a USB serial bridge passes
        # nothing on to a port no program has opened. _seq_unplugged: the device's seq at the
        # first sample that did not reach the host (None after a power cycle: a new run).
        self._awaiting_host = False
        self._seq_unplugged: int | None = None
        self._backlog = bytearray()
        # The bytes of the frame the line is in the middle of (a write the pty took only part
        # of): pulled now, that frame is lost with the rest of the backlog.
        self._on_line_partial = b""
        self._plug()

    @property
    def port(self) -> str:
        return str(self.link) if self.link is not None else self.slave_path

    # ---- pty ----

    def _plug(self) -> None:
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)
        os.set_blocking(self._master, False)
        self.slave_path = os.ttyname(self._slave)
        if self.link is not None:
            tmp = self.link.with_name(self.link.name + ".tmp")
            tmp.unlink(missing_ok=True)
            tmp.symlink_to(self.slave_path)
            tmp.replace(self.link)
        self._stop.clear()
        self._threads = [threading.Thread(target=self._serve_rx, daemon=True, name="dummy-rx")]
        if self.paced:
            self._threads.append(threading.Thread(target=self._serve_samples, daemon=True, name="dummy-tx"))
        for t in self._threads:
            t.start()

    def _unplug_fds(self, *, let_host_drain: bool = False) -> None:
        self._stop.set()
        self._wake.set()
        for t in self._threads:
            if t is not threading.current_thread():
                t.join()
        if let_host_drain and self._slave >= 0:
            self._wait_for_host_to_read()
        for fd in (self._master, self._slave):
            if fd >= 0:
                os.close(fd)
        self._master = self._slave = -1

    def _wait_for_host_to_read(self, timeout_s: float = 0.5) -> None:
        """Give the host the bytes already on the line (pulled between frames, so that
        `samples_lost_unplugged` is exact); a host that is not reading gets `timeout_s`."""
        deadline = time.monotonic() + timeout_s
        unread = array.array("i", [0])
        while time.monotonic() < deadline:
            fcntl.ioctl(self._slave, termios.FIONREAD, unread)
            if unread[0] == 0:
                return
            time.sleep(0.002)

    def unplug(self) -> None:
        """The cable is pulled: the port disappears; the device keeps sampling (own power).

        What was already on the line reaches the host first; what the device had queued and
        everything it takes from now on is lost, as `replug()` and the host's first bytes count.
        """
        self._unplug_fds(let_host_drain=True)
        with self._lock:
            if self._seq_unplugged is None and not self._awaiting_host:
                queued = _samples_in(self._on_line_partial + self._backlog + self.device.tx)
                self._seq_unplugged = (self.device.seq - queued) & 0xFFFF
        if self.link is not None:
            self.link.unlink(missing_ok=True)

    def replug(self, power_cycle: bool = False) -> None:
        """The cable is back (a new pty behind the same link). power_cycle: it was USB-powered."""
        if self._master >= 0:
            self.unplug()
        with self._lock:
            if power_cycle:
                self.device.power_on(RESET_POWER_ON, self.clock())
                self._seq_unplugged = None
            self._backlog.clear()  # what sat in the USB bridge is gone with the cable
            self._on_line_partial = b""
            self._awaiting_host = True
        self._plug()

    def _host_spoke(self) -> None:
        """The first bytes from a host after a replug: from now on the line carries samples."""
        self.device.advance(self.clock())
        self.device.tx.clear()  # taken while no program had the port open
        if self._seq_unplugged is not None:
            self.samples_lost_unplugged += (self.device.seq - self._seq_unplugged) & 0xFFFF
        self._awaiting_host, self._seq_unplugged = False, None

    def close(self) -> None:
        self._unplug_fds()
        if self.link is not None:
            self.link.unlink(missing_ok=True)

    def __enter__(self) -> EmulatedDummy:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def inject(self, data: bytes) -> None:
        """Put raw bytes on the line to the host (noise, a half frame) between frames."""
        with self._lock:
            self.device.tx += data
            self._flush()

    # ---- serving ----

    def step(self, t_s: float | None = None) -> None:
        """Advance a stepped device to `t_s` (default: clock()) and send what it produced."""
        with self._lock:
            self.device.advance(self.clock() if t_s is None else t_s)
            self._flush()

    def _flush(self) -> None:
        """Move the device's transmit bytes to the line and put what the pty takes on it.

        Between the two sits a bounded backlog, the USB bridge's and the host driver's buffers:
        the device never waits for the host, and what overflows the backlog is lost (counted in
        `lost_bytes`), as it is with a host that stops reading a real dummy.
        """
        tx, backlog = self.device.tx, self._backlog
        if self._awaiting_host:
            tx.clear()
            return
        if tx:
            if len(backlog) + len(tx) <= BRIDGE_BUFFER_BYTES:
                backlog += tx
            else:
                self.lost_bytes += len(tx)
            tx.clear()
        if not backlog or self._master < 0:
            return
        try:
            n = os.write(self._master, backlog)
        except BlockingIOError:
            return
        except OSError as e:  # no reader side any more: the bytes are lost, as on a dead cable
            if e.errno != errno.EIO:
                raise
            n = len(backlog)
        written = bytes(backlog[:n])
        end = written.rfind(0)  # the frame delimiter
        self._on_line_partial = self._on_line_partial + written if end < 0 else written[end + 1 :]
        del backlog[:n]

    def _serve_samples(self) -> None:
        while not self._stop.is_set():
            with self._lock:
                self.device.advance(self.clock())
                self._flush()
                wait = self.device.next_instant_s() - self.clock()
            self._wake.wait(min(max(wait, 0.0), 0.005 if self._backlog else 0.05))
            self._wake.clear()

    def _serve_rx(self) -> None:
        while not self._stop.is_set():
            try:
                ready, _, _ = select.select([self._master], [], [], 0.02)
                data = os.read(self._master, 4096) if ready else b""
            except OSError:
                return
            if data:
                with self._lock:
                    if self._awaiting_host:
                        self._host_spoke()
                    self.device.receive(data, self.clock())
                    self._flush()
                self._wake.set()
            elif not self.paced:
                with self._lock:
                    self._flush()


def _samples_in(wire: bytes | bytearray) -> int:
    """How many whole SAMPLE frames `wire` holds (bytes queued for the line, never sent)."""
    return sum(isinstance(i, Accepted) and isinstance(i.frame, Sample) for i in Deframer().feed(bytes(wire)))
