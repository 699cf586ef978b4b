"""What stands between a motion's target and the robot: time-bounded commands and the host's stalls.

A motion (the eq. 3 line's `Commander`, or any other with the same `step(dt_s)`) says where the
joints should be; what is commanded is `SpeedBound`'s: the last command moved towards that
target by at most the speed limit times the controller time since the last step, the whole step
scaled so that its joint-space direction is kept. The loop acts only on a message it takes
fresh (`is_fresh`): a backlog after the host stalled is judged and skipped, so the motion resumes
from where its command was and never catches up on the time it lost. The reply process bounds
each reply once more per FRI cycle (`robot.fri.command.StepBound`).

`StallWatch` notices the host's own stalls: the loop's turns are at most a queue timeout apart,
so a longer gap means the host did not take messages (SIGSTOP, swap, a step that took that long),
not that the robot fell silent; the controller's messages that queued meanwhile say it kept
sending.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

FRESH_S = 0.25  # a message taken later than this after its arrival is a backlog's
MAX_STEP_PERIODS = 5.0  # a step covers at most this many send periods (the reply process spreads it)
HOST_STALL_S = 0.5  # a gap between the loop's turns longer than this is a stall of the host
# A motion's own rate falls from full at GOVERN_FROM of the limit in the measured joints to
# nothing at GOVERN_STOP: the arm, once the set point stops, runs on by what the spring stored
# (the prop's release at the end of 330/200's lowering: from 0.7 to 0.96 x)
GOVERN_FROM, GOVERN_STOP = 0.5, 0.8
# A lowering gathers nothing and keeps a wider margin: coming down past vertical the forearm runs
# ahead of its set point (docs/identify.md, "The eq. 3 line's lowering"), and an active lift that
# took the humerus 65-80 deg up (a slipping ring) came down at 1.04-1.08 x with the margin above
LOWER_GOVERN_FROM, LOWER_GOVERN_STOP = 0.3, 0.6
REVERSE_SHARE = 0.5  # past GOVERN_STOP a motion's set point goes back its own way at up to this share
SUPPORT_DECLINE_N_S = 1.0  # a lowering slows once the spring lets go of the arm faster than this
SUPPORT_CREEP = 0.1  # and at twice that, it creeps at this share of its rate
SUPPORT_WINDOW_S = 0.5


class MeasuredSpeed:
    """The robot's measured joints' speed over the last `window_s`, as a share of `limit_rad_s`.

    Under Cartesian impedance the commanded joints do not move the robot's joints, the spring
    and the arm do: a bound on the command does not bound what the robot's own speed monitor
    sees. A motion reads this to slow down before the measured joints reach the limit.
    """

    def __init__(self, limit_rad_s: np.ndarray, window_s: float = 0.1) -> None:
        self.limit_rad_s = np.asarray(limit_rad_s, float)
        self.window_s = window_s
        self._history: list[tuple[float, np.ndarray]] = []
        self.share = 0.0  # the fastest joint over the window, as a share of its limit

    def add(self, t_s: float, joints_rad: np.ndarray) -> float:
        self._history.append((t_s, np.asarray(joints_rad, float)))
        while len(self._history) > 2 and t_s - self._history[1][0] >= self.window_s:
            self._history.pop(0)
        t0, q0 = self._history[0]
        if t_s - t0 >= 0.5 * self.window_s:
            self.share = float(np.max(np.abs(self._history[-1][1] - q0) / (t_s - t0) / self.limit_rad_s))
        return self.share

    def pace(self, start: float = GOVERN_FROM, stop: float = GOVERN_STOP) -> float:
        """The share of its own rate a motion may take now (1 below `start`, 0 from `stop`)."""
        return float(np.clip((stop - self.share) / (stop - start), 0.0, 1.0))

    def brake(self, stop: float = GOVERN_STOP) -> float:
        """How far past `stop` the measured joints run: 0 there, 1 at the limit itself."""
        return float(np.clip((self.share - stop) / (1.0 - stop), 0.0, 1.0))


class SupportWatch:
    """How fast the spring lets go of the arm: the grasp force's decline over SUPPORT_WINDOW_S.

    A forearm propped on its hand does not follow its set point down until the spring has let go
    of most of it, and a set point run on fast below it then lets it fall nearly unsupported once
    it slides (330/200 at 10 % of joint speed, the active motion: 8 to 3 N in 1 s, and the fall
    took the robot's joints to 1.0 x their limit). A forearm tipping past vertical runs ahead of
    its set point the same way (the eq. 3 line's lowering, same arm and speed: the elbow 95 to
    63 deg in 3 s, 1.34 x).
    """

    def __init__(self) -> None:
        self._history: list[tuple[float, float]] = []  # (t_s, |force| N)

    def add(self, t_s: float, force_n: float) -> None:
        self._history.append((t_s, force_n))
        while len(self._history) > 2 and t_s - self._history[1][0] >= SUPPORT_WINDOW_S:
            self._history.pop(0)

    def pace(self) -> float:
        """The share of its rate a lowering may take now: 1 while the force declines slower than
        SUPPORT_DECLINE_N_S, SUPPORT_CREEP from twice that."""
        if len(self._history) < 2:
            return 1.0
        (t0, f0), (t1, f1) = self._history[0], self._history[-1]
        if t1 - t0 < 0.5 * SUPPORT_WINDOW_S:
            return 1.0
        decline = (f0 - f1) / (t1 - t0)
        return float(np.clip(2.0 - decline / SUPPORT_DECLINE_N_S, SUPPORT_CREEP, 1.0))


class SpeedBound:
    """Commands from targets: each within `limit_rad_s` x dt of the last (rad, rad/s)."""

    def __init__(self, limit_rad_s: np.ndarray) -> None:
        self.limit_rad_s = np.asarray(limit_rad_s, float)
        self.last_rad: np.ndarray | None = None  # the command last handed to the reply process
        self.limited = 0  # steps the bound held back
        self.peak_share = 0.0  # the largest step asked for, as a share of what the limit allowed

    def start(self, joints_rad: np.ndarray) -> None:
        """Where the robot is held when the motion starts (the first command's reference)."""
        self.last_rad = np.asarray(joints_rad, float).copy()

    def bound(self, target_rad: np.ndarray, dt_s: float) -> np.ndarray:
        target = np.asarray(target_rad, float)
        if self.last_rad is None:
            self.start(target)
            return target.copy()
        step = target - self.last_rad
        allowed = self.limit_rad_s * max(dt_s, 0.0)
        with np.errstate(divide="ignore", invalid="ignore"):
            share = np.where(allowed > 0, np.abs(step) / allowed, np.where(step != 0, np.inf, 0.0))
        over = float(np.max(share))
        self.peak_share = max(self.peak_share, over if np.isfinite(over) else self.peak_share)
        if over > 1.0:
            self.limited += 1
            step = step / over if np.isfinite(over) else np.zeros_like(step)
        self.last_rad = self.last_rad + step
        return self.last_rad.copy()


def is_fresh(t_now_ns: int, t_received_ns: int) -> bool:
    """Whether a message taken now arrived recently enough to move the robot on."""
    return t_now_ns - t_received_ns <= FRESH_S * 1e9


def step_dt_s(t_ns: int, t_last_step_ns: int | None, send_period_ms: int) -> float:
    """Controller time for the motion's next step: since the last step, at most MAX_STEP_PERIODS."""
    if t_last_step_ns is None:
        return 0.0
    return min(max((t_ns - t_last_step_ns) * 1e-9, 0.0), MAX_STEP_PERIODS * send_period_ms / 1000)


@dataclass
class HostStall:
    t_s: float  # when the loop ran again, since the loop began (monotonic)
    duration_s: float


class StallWatch:
    """The loop's own turns on the monotonic clock; `tick()` returns a stall when there was one."""

    def __init__(self) -> None:
        self.t0 = self._last = time.monotonic()
        self.stalls: list[HostStall] = []

    def tick(self) -> HostStall | None:
        now = time.monotonic()
        gap, self._last = now - self._last, now
        if gap <= HOST_STALL_S:
            return None
        stall = HostStall(now - self.t0, gap)
        self.stalls.append(stall)
        return stall
