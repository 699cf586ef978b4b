"""Where along the line the robot is commanded, moment by moment: lift, stop, lower, rest.

The command is the line's joint positions at path parameter s (`path.LiftPath`). s moves at
up to the line's limit rate (every joint within 2.5 % of its maximum speed), with ramps of
constant acceleration at either end, so the overlay never jumps. `stop(reason)` brakes to rest on
the line and then lowers: s runs back to 0, the grasp pose the arm rested at, along the path it
came. The line's end is a stop like any other. `held` (set by the loop while the grasp force is
over its limit after a stop) brakes the lowering to rest where it is until it is cleared. In every
phase the rate is paced by the robot's measured joints (`safety.MeasuredSpeed.pace`): under
Cartesian impedance the arm and the spring move them, not the command alone; the lowering from
a lower share (`safety.LOWER_GOVERN_FROM`). The lowering also
slows while the spring lets go of the arm fast (`safety.SupportWatch`), and when the measured
joints run on past the pace's stop all the same (the forearm sliding off its propped hand) the
command goes back up the line a little, so the spring takes up the arm's weight sooner than the
fall alone would: the same brake as the active motion's (docs/identify.md, "The measured joints
in every phase").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from dummyarm.identify.path import LiftPath
from dummyarm.identify.safety import (
    LOWER_GOVERN_FROM,
    LOWER_GOVERN_STOP,
    REVERSE_SHARE,
    MeasuredSpeed,
    SupportWatch,
)

RAMP_S = 1.0  # time to reach (or leave) the limit rate
SLOW_S = 0.2  # a slowing for the measured joints takes effect within this (from the full rate)
RATE_MARGIN = 0.98  # the commanded rate stays this share below the limit (interpolation between grid poses)

LIFTING, STOPPING, LOWERING, REST = "lifting", "stopping", "lowering", "rest"


@dataclass
class StopRecord:
    reason: (
        str  # "determined", "force", "joint_range", "workspace", "speed", "session", "line_end", "operator"
    )
    detail: str
    s: float  # path parameter when the stop was decided
    t_s: float  # time since the lift began


class Commander:
    """Advance with `step(dt_s)`; it returns the joint command for now."""

    def __init__(self, path: LiftPath, ramp_s: float = RAMP_S) -> None:
        self.path = path
        self.rate_max = path.max_rate_per_s * RATE_MARGIN
        self.accel = self.rate_max / ramp_s
        self.s = 0.0
        self.rate = 0.0  # ds/dt
        self.t_s = 0.0
        self.phase = LIFTING
        self.stopped: StopRecord | None = None
        self.s_max = 0.0  # the furthest point commanded
        self.held = False  # lowering paused: the grasp force is over its limit
        self.measured_speed = MeasuredSpeed(path.speed_limit_rad_s)
        self.support = SupportWatch()

    def observe(self, sample: object, snapshot: object, force_base_n: np.ndarray) -> None:
        """The line is planned once, before the lift; the measured joints pace the rate along it."""
        t_ns, joints = getattr(sample, "t_robot_ns", None), getattr(sample, "joints_rad", None)
        if t_ns is None:
            return
        self.support.add(t_ns * 1e-9, float(np.linalg.norm(force_base_n)))
        if joints is not None:
            self.measured_speed.add(t_ns * 1e-9, joints)

    def stop(self, reason: str, detail: str = "") -> None:
        """Brake and lower; the first stop decides the reason."""
        if self.stopped is None:
            self.stopped = StopRecord(reason, detail, self.s, self.t_s)
        if self.phase == LIFTING:
            self.phase = STOPPING

    def _toward(self, target_rate: float, dt_s: float, pace: float | None = None, fast: bool = False) -> None:
        """The rate towards `target_rate` at the ramps' acceleration. With `pace` (the share of its
        rate the motion may take, besides the measured joints' own share) the target is scaled by
        both and a slowing takes effect within SLOW_S; `fast`: any change within SLOW_S."""
        step = self.accel * dt_s
        if pace is not None:
            govern = (LOWER_GOVERN_FROM, LOWER_GOVERN_STOP) if self.phase == LOWERING else ()
            target_rate *= min(pace, self.measured_speed.pace(*govern))
            fast = fast or (abs(target_rate) < abs(self.rate) and target_rate * self.rate >= 0.0)
        if fast:
            step = max(step, abs(self.rate_max) * dt_s / SLOW_S)
        self.rate = min(max(target_rate, self.rate - step), self.rate + step)

    def step(self, dt_s: float) -> np.ndarray:
        """Move the command on by dt_s seconds; the joint positions to command now."""
        dt_s = min(max(dt_s, 0.0), 0.1)  # a stalled host never makes the command jump
        self.t_s += dt_s
        if self.phase == LIFTING:
            braking = self.rate**2 / (2.0 * self.accel)
            if 1.0 - self.s <= braking:  # the line's end: brake so as to stop on it
                self.stop("line_end", "the whole eq. 3 line was run")
            else:
                self._toward(self.rate_max, dt_s, pace=1.0)
        if self.phase == STOPPING:
            self._toward(0.0, dt_s)
            if self.rate <= 0.0:
                self.rate = 0.0
                self.phase = LOWERING
        elif self.phase == LOWERING and self.held:
            self._toward(0.0, dt_s)  # the same ramp as a stop: never a jerk into the arm
        elif self.phase == LOWERING:
            brake = self.measured_speed.brake(LOWER_GOVERN_STOP)
            if brake > 0.0:  # the arm runs on down: the command goes back up the line
                self._toward(brake * REVERSE_SHARE * self.rate_max, dt_s, fast=True)
            elif self.rate <= 0.0 and self.s <= self.rate**2 / (2.0 * self.accel):
                self._toward(0.0, dt_s)
                if self.rate >= 0.0 or self.s <= 0.0:
                    self.rate, self.s, self.phase = 0.0, 0.0, REST
            else:
                self._toward(-self.rate_max, dt_s, pace=self.support.pace())
        self.s = min(max(self.s + self.rate * dt_s, 0.0), 1.0)
        self.s_max = max(self.s_max, self.s)
        return self.path.joints_at(self.s)

    @property
    def done(self) -> bool:
        return self.phase == REST
