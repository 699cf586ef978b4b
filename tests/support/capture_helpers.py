"""Test helpers: an emulated bench on the real wire paths (dummy on a pty, robot over FRI/UDP or CAN)."""

from __future__ import annotations

import collections
import contextlib
import tempfile
import time
from dataclasses import dataclass

import numpy as np
from dummyarm.capture.record import CaptureConfig, record
from dummyarm.capture.replay import decode_serial
from dummyarm.dummy.emulated_port import EmulatedDummy
from dummyarm.dummy.emulator import DummyDevice, sine_sweep

# A bent, non-singular LBR pose; the emulated controller lifts A2/A4 slowly around it.
Q0 = np.array([0.1, 0.5, 0.0, -1.4, 0.0, 0.8, 0.0])


# The emulated controller's clock: the host's monotonic clock on another epoch, so the true host
# time of every datagram is its timestamp less this.
CONTROLLER_EPOCH_NS = 1_700_000_000 * 10**9


class LiftingArm:
    """FRI joint source: A2 and A4 move the TCP up and forwards; controller clock in ns.

    The timestamp is read from a running clock when the message is built, as a controller's is
    (a counter of send periods would lose time at every send the emulator overran).
    """

    def __init__(self, send_period_ms: int):
        self.t0_ns = time.monotonic_ns()
        self.calls = 0

    def __call__(self):
        from dummyarm.robot.fri.emulator import JointState

        self.calls += 1
        now_ns = time.monotonic_ns()
        s = (now_ns - self.t0_ns) * 1e-9
        q = Q0.copy()
        q[1] += 0.15 * np.sin(0.8 * s)
        q[3] += 0.25 * np.sin(0.8 * s)
        return JointState(position_rad=q, timestamp_ns=now_ns + CONTROLLER_EPOCH_NS)


@dataclass
class Bench:
    emulated_dummy: EmulatedDummy
    dummy: object  # SerialDummyLink
    robot: object | None  # FriStream or CanStream
    controller: object | None  # EmulatedFriController or EmulatedPiper


@contextlib.contextmanager
def emulated_bench(robot: str | None = "fri", send_period_ms: int = 2, cal_table=None, arm=None):
    from dummyarm.dummy.links.serial import SerialDummyLink

    device = DummyDevice(sine_sweep([500.0] * 6, 80.0, 2.0), noise_counts=0.3, seed=1, device_id=0xDA0001)
    device.cal_table = cal_table  # the EEPROM's calibration table (None: none stored)
    with contextlib.ExitStack() as stack:
        # A stable name for the port, as udev gives a real dummy: a replug gets the first free
        # /dev/pts/N, which on a shared machine another program may have taken meanwhile.
        port_name = f"{stack.enter_context(tempfile.TemporaryDirectory())}/ttyDUMMY"
        emu = stack.enter_context(EmulatedDummy(device, link=port_name))
        link = stack.enter_context(SerialDummyLink(emu.port))
        stream = controller = None
        if robot == "fri":
            from dummyarm.robot.fri.client import FriStream
            from dummyarm.robot.fri.emulator import EmulatedFriController

            stream = stack.enter_context(FriStream(port=0, host="127.0.0.1", silence_timeout_s=0.3))
            controller = EmulatedFriController(
                (arm or LiftingArm)(send_period_ms), client=stream.address, send_period_ms=send_period_ms
            )
            stack.callback(controller.close)
            controller.open_session()
            controller.start()
        elif robot == "can":
            import can
            from dummyarm.robot.can.emulator import EmulatedPiper, PiperState
            from dummyarm.robot.can.stream import CanStream

            channel = f"capture-{time.monotonic_ns()}"
            stream = stack.enter_context(CanStream("virtual", channel))
            tx = can.Bus(interface="virtual", channel=channel)
            stack.callback(tx.shutdown)
            t0 = time.monotonic()

            def state():
                s = time.monotonic() - t0
                return PiperState((300.0 + 20 * s, 10.0, 200.0 + 30 * s), (180.0, -10 * s, 0.0))

            controller = EmulatedPiper(tx, state, rate_hz=100.0)
            stack.callback(controller.stop)
            controller.start()
        yield Bench(emu, link, stream, controller)


def capture(out_dir, robot="fri", duration_s=1.5, during=None, cal_table=None, **config):
    """Capture `duration_s` from an emulated bench; `during(bench)` runs in parallel (faults)."""
    import threading

    with emulated_bench(robot, cal_table=cal_table) as bench:
        worker = None
        if during is not None:
            worker = threading.Thread(target=during, args=(bench,), daemon=True)
            worker.start()
        result = record(bench.dummy, bench.robot, out_dir, CaptureConfig(**config), duration_s=duration_s)
        if worker is not None:
            worker.join(timeout=5)
    return result


def device_us_of(s) -> np.ndarray:
    """The device time of each recorded joint state, from its raw frame: frames read in one
    chunk share a receive time, so a frame is matched by receive time and its exact angles."""
    t_recv, t_us, counts10 = decode_serial(s.raw["serial"], collections.Counter())
    angles = s.calibration.angles_rad(counts10)
    by_key = {(int(r), a.tobytes()): int(t) for r, a, t in zip(t_recv, angles, t_us, strict=True)}
    return np.array(
        [by_key[(int(r), a.tobytes())] for r, a in zip(s.dummy.t_host_ns, s.dummy.angles_rad, strict=True)]
    )
