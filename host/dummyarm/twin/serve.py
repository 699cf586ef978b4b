"""`dummyarm twin serve`: the emulated bench alone, paced to the wall clock, for any lab tool.

The dummy is on a pty (its path is printed); the robot sends FRI to a client address or PiPER
frames on a CAN interface. The emulated controller plays a Sunrise application with an FRI
overlay: it opens the session (MONITORING_WAIT; MONITORING_READY once the client answers well),
starts commanding when the identification motion begins (COMMANDING_WAIT, then COMMANDING_ACTIVE
once the client's joint command matches the interpolator), closes the session at the motion's end
(IDLE). A commanding client's joint positions minus the interpolator position it was sent are a
joint overlay: they shift the impedance controller's set point by J dq, inside the workspace and
force limits (an echoing client, like the vendor's default one, changes nothing).
"""

from __future__ import annotations

import threading
from collections.abc import Callable

import numpy as np

from dummyarm import params as hw
from dummyarm.twin.bench import BenchOptions, EmulatedBench
from dummyarm.twin.sim import SETTLE_S, Twin

OVERLAY_DEADBAND_RAD = 1e-4  # a command this close to the measured joints is an echo, not a move
READY_WAIT_S = 30.0  # wall time the controller waits for a client before moving anyway


def serve(
    l1_mm: float,
    l2_mm: float,
    options: BenchOptions,
    fri_client: tuple[str, int],
    announce: Callable[[str], None] = print,
    stop: threading.Event | None = None,
    speed_fraction: float | None = None,
) -> dict[str, int]:
    """Run one identification on the wall clock; returns the FRI session's state transitions seen."""
    stop = stop or threading.Event()
    params = hw.load().with_lengths(l1_mm, l2_mm)
    twin = Twin(params) if speed_fraction is None else Twin(params, speed_fraction=speed_fraction)
    seen: dict[str, int] = {}
    with EmulatedBench(twin, options, lockstep=False, fri_client=fri_client, open_host_links=False) as bench:
        announce(f"dummy: {bench.dummy_device.port}")
        if bench.fri is not None:
            announce(f"robot: FRI to {fri_client[0]}:{fri_client[1]} every {options.fri_send_period_ms} ms")
            twin.joint_overlay = lambda t: _overlay(bench)
        else:
            announce(f"robot: PiPER frames on {options.can_interface} {bench.can_channel_info}")

        def each(t: Twin) -> None:
            bench.step(t)
            if bench.fri is not None:
                _drive_session(bench, t, seen)
            if stop.is_set():
                raise _Stopped

        try:
            twin.advance(SETTLE_S, each)
            _wait_ready(bench, stop)
            bench.resync_wall()
            twin.identify(each)
        except _Stopped:
            pass
        if bench.fri is not None:
            bench.fri.stop_commanding()
            bench.fri.close_session()
            seen["IDLE"] = seen.get("IDLE", 0) + 1
    return seen


class _Stopped(Exception):
    pass


def _wait_ready(bench: EmulatedBench, stop: threading.Event) -> None:
    """Keep the session alive (paced) until the client has brought it to MONITORING_READY."""
    if bench.fri is None:
        return
    from dummyarm.robot.fri.messages import SessionState

    waited = 0.0
    while bench.fri.session_state != SessionState.MONITORING_READY and waited < READY_WAIT_S:
        if stop.is_set():
            raise _Stopped
        bench.fri.step()
        period = bench.options.fri_send_period_ms / 1000
        stop.wait(period)
        waited += period


def _drive_session(bench: EmulatedBench, twin: Twin, seen: dict[str, int]) -> None:
    from dummyarm.robot.fri.messages import SessionState, state_name

    fri = bench.fri
    state = fri.session_state
    seen[state_name(state)] = seen.get(state_name(state), 0) + 1
    if twin.path is not None and state == SessionState.MONITORING_READY:
        fri.start_commanding()


def _overlay(bench: EmulatedBench) -> np.ndarray | None:
    """The client's joint overlay: its command minus the interpolator position it was sent."""
    from dummyarm.robot.fri.emulator import COMMANDING

    cmd, ipo = bench.fri.commanded_joint_position_rad, bench.last_ipo_rad
    if cmd is None or ipo is None or bench.fri.session_state not in COMMANDING:
        return None
    dq = np.asarray(cmd, float) - ipo
    return dq if np.max(np.abs(dq)) >= OVERLAY_DEADBAND_RAD else None
