"""The twin's devices on the bench's real wire paths, stepped by the simulation.

- dummy "emulated": dummyarm.dummy.emulator's DummyDevice on a pty, fed the potentiometer counts
  of the twin's joints (the same bytes the firmware sends);
- dummy "firmware": the real firmware in the simavr harness (dummyarm.dummy.simavr), fed the
  potentiometer voltages through its lock-step schedule pipe, its UART on a pty;
- robot "fri": dummyarm.robot.fri.emulator's emulated controller sending FRIMonitoringMessages over UDP;
- robot "can": dummyarm.robot.can.emulator's emulated PiPER sending its feedback frames on a python-can
  bus (udp_multicast, or slcan over a socat pty pair).

Each device is advanced by `step(t_s)` from the simulation loop. `sent()` tells how many units
(samples, messages, frame sets) it put on the wire, so the bench can wait for the host to have
received them: lock-step, nothing lost however fast the simulation runs.
"""

from __future__ import annotations

import contextlib
import os
import re
import subprocess
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from dummyarm.dummy.simavr import launch_harness, missing_binaries
from dummyarm.errors import DummyarmError
from dummyarm.firmware_build import HOW_TO_BUILD

SCHEDULE_PERIOD_S = 0.001  # one voltage line per controller cycle


class EmulatedDummyDevice:
    """The protocol-exact emulated dummy on a pty, counts from `counts_of(t_s)`."""

    def __init__(
        self,
        counts_of: Callable[[float], np.ndarray],
        clock_s: Callable[[], float],
        noise_counts: float,
        seed: int,
    ) -> None:
        from dummyarm.dummy.emulated_port import EmulatedDummy
        from dummyarm.dummy.emulator import DummyDevice

        self.device = DummyDevice(lambda t: tuple(counts_of(t)), noise_counts=noise_counts, seed=seed)
        self.emulated = EmulatedDummy(self.device, paced=False, clock=clock_s)
        self.port = self.emulated.port

    def step(self, t_s: float) -> None:
        self.emulated.step(t_s)

    def sent(self) -> int:
        return int(self.device.stats["samples"])

    def close(self) -> None:
        self.emulated.close()


class FirmwareDummyDevice:
    """The real firmware in simavr, its ADC fed the twin's potentiometer voltages (lock-step)."""

    def __init__(
        self, millivolts_of: Callable[[float], np.ndarray], sim: Path | None = None, elf: Path | None = None
    ) -> None:
        missing = missing_binaries(sim, elf)
        if missing:
            names = " and ".join(str(p) for p in missing)
            raise DummyarmError(f"the firmware-in-the-loop dummy needs {names}: {HOW_TO_BUILD}")
        self.millivolts_of = millivolts_of
        self._dir = tempfile.TemporaryDirectory(prefix="dummyarm-fw-")
        pty_file = Path(self._dir.name) / "pty"
        read_fd, self._write_fd = os.pipe()
        self.proc = launch_harness(
            "--uart", "pty", "--pty-file", str(pty_file), "--schedule-fd", str(read_fd),
            elf=elf, sim=sim, pass_fds=(read_fd,), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
        )  # fmt: skip
        os.close(read_fd)
        self._pipe = os.fdopen(self._write_fd, "w", buffering=1, encoding="ascii")
        self._last_t_s = -1.0
        self.step(0.0)
        deadline = time.monotonic() + 10.0
        while not (pty_file.is_file() and pty_file.read_text(encoding="utf-8").strip()):
            if self.proc.poll() is not None or time.monotonic() > deadline:
                err = self.proc.stderr.read().decode(errors="replace") if self.proc.stderr else ""
                self.close()
                raise DummyarmError(f"the simavr firmware harness did not start: {err.strip()[:300]}")
            time.sleep(0.01)
        self.port = pty_file.read_text(encoding="utf-8").strip()

    def step(self, t_s: float) -> None:
        """Give the firmware the voltages from t_s on; it may now run up to t_s."""
        if t_s - self._last_t_s < SCHEDULE_PERIOD_S - 1e-9:
            return
        mv = self.millivolts_of(t_s)
        try:
            self._pipe.write(f"{t_s:.6f} " + " ".join(str(round(v)) for v in mv) + "\n")
        except BrokenPipeError:
            raise DummyarmError("the simavr firmware harness stopped") from None
        self._last_t_s = t_s

    def sent(self) -> int | None:
        return None  # the firmware's count is its own; the bench waits on the host's time instead

    def close(self) -> None:
        with contextlib.suppress(OSError):
            self._pipe.close()
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
        self._dir.cleanup()


class SocatPtyPair:
    """Two linked pseudo-terminals (socat): the slcan adapter's line for the CAN path."""

    def __init__(self) -> None:
        try:
            self.proc = subprocess.Popen(
                ["socat", "-d", "-d", "pty,raw,echo=0", "pty,raw,echo=0"], stderr=subprocess.PIPE, text=True
            )
        except FileNotFoundError:
            raise DummyarmError("the slcan CAN path needs socat (apt install socat)") from None
        paths: list[str] = []
        while len(paths) < 2:
            line = self.proc.stderr.readline() if self.proc.stderr else ""
            if not line:
                raise DummyarmError("socat did not open a pty pair")
            paths += re.findall(r"PTY is (\S+)", line)
        self.device_side, self.host_side = paths

    def close(self) -> None:
        self.proc.terminate()
        with contextlib.suppress(subprocess.TimeoutExpired):
            self.proc.wait(timeout=5)
