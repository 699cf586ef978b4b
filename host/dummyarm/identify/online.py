"""The online estimator as the stop rule reads it: fed every sample, a `Snapshot` whenever one is due.

`dummyarm.estimate.online.OnlineEstimator` is fed every sample. A full joint fit is costly and
its cost grows with the path, so a fresh one is taken no more often than keeps its share of the
robot's time below `MAX_SHARE` (and at least `MIN_PERIOD_S` apart): on the bench the loop then
keeps up with the robot. The twin's lock-step waits for the loop, so there a fit is taken every
`min_period_s` whatever it costs. An
estimator whose `update()` already returns a cheap state every sample (it has `result()`) is
read every sample. Either way the elbow and the arm's joint angles at the latest sample follow
from the lengths and the shoulder by eqs. 29-30.
"""

from __future__ import annotations

import contextlib
import math
import time
from dataclasses import dataclass

from dummyarm.errors import DummyarmError
from dummyarm.estimate.online import OnlineEstimator
from dummyarm.estimate.result import EstimateResult

MAX_SHARE = 0.25  # of the robot's time that full fits may take
MIN_PERIOD_S = 0.1  # robot time between full fits, at least


@dataclass(frozen=True)
class Snapshot:
    """The estimate at one sample (mm, deg): what the stop rules need."""

    t_s: float
    l1_mm: float
    l1_halfwidth_mm: float
    l2_mm: float
    l2_halfwidth_mm: float
    flagged_determined: bool  # the estimator's own l_h1 flag
    elbow_travel_mm: float  # the elbow now against the elbow at the first sample, with this l_h2
    q1_deg: float  # the arm's shoulder and elbow flexion at this sample (eq. 29)
    q2_deg: float
    shoulder_xz_mm: tuple[float, float]
    elbow_xz_mm: tuple[float, float]
    grasp_xz_mm: tuple[float, float]


def _ci_half(ci: tuple[float, float] | None) -> float:
    return math.inf if ci is None else (ci[1] - ci[0]) / 2.0


class OnlineFit:
    """Feed with `update(t, x, z, psi)`; it returns a Snapshot when a fresh estimate is in, else None."""

    def __init__(self, min_period_s: float = MIN_PERIOD_S, max_share: float = MAX_SHARE) -> None:
        self.min_period_s, self.max_share = min_period_s, max_share
        self.estimator = OnlineEstimator()
        self.cheap = hasattr(self.estimator, "result")  # a state every sample, the batch fit on demand
        if not self.cheap:
            self.estimator.every = 1 << 62  # update() only collects; estimate() when due
        self._first: tuple[float, float, float] | None = None
        self._next_fit_s = 0.0
        self.result: EstimateResult | None = None  # the last full fit

    def update(self, t_s: float, x_mm: float, z_mm: float, psi_rad: float) -> Snapshot | None:
        if self._first is None:
            self._first = (x_mm, z_mm, psi_rad)
        state = self.estimator.update(t_s, x_mm, z_mm, psi_rad)
        if self.cheap:
            if state is None or not math.isfinite(state.l1_mm):
                return None
            return self._snapshot(
                t_s,
                (x_mm, z_mm, psi_rad),
                state.l1_mm,
                state.l1_halfwidth_mm,
                state.l2_mm,
                state.l2_halfwidth_mm,
                state.shoulder_x_mm,
                state.shoulder_z_mm,
                bool(state.l1_determined),
            )
        if t_s < self._next_fit_s:
            return None
        wall = time.perf_counter()
        try:
            res = self.estimator.estimate()
        except DummyarmError:
            return None  # not enough arc yet
        finally:
            cost = time.perf_counter() - wall
            self._next_fit_s = t_s + max(self.min_period_s, cost / self.max_share)
        self.result = res
        return self._snapshot(
            t_s,
            (x_mm, z_mm, psi_rad),
            res.l1_mm,
            _ci_half(res.l1_ci95_mm),
            res.l2_mm,
            _ci_half(res.l2_ci95_mm),
            res.shoulder_x_mm,
            res.shoulder_z_mm,
            res.l1_determined,
        )

    def _snapshot(
        self,
        t_s: float,
        now: tuple[float, float, float],
        l1: float,
        h1: float,
        l2: float,
        h2: float,
        sx: float,
        sz: float,
        flag: bool,
    ) -> Snapshot:
        x, z, psi = now
        ex, ez = x - l2 * math.cos(psi), z - l2 * math.sin(psi)
        x0, z0, psi0 = self._first or now
        rx, rz = x0 - l2 * math.cos(psi0), z0 - l2 * math.sin(psi0)
        q1 = math.atan2(ez - sz, ex - sx)
        q2 = math.remainder(psi - q1, 2 * math.pi)
        return Snapshot(
            t_s,
            l1,
            h1,
            l2,
            h2,
            flag,
            math.hypot(ex - rx, ez - rz),
            math.degrees(q1),
            math.degrees(q2),
            (sx, sz),
            (ex, ez),
            (x, z),
        )

    def final(self) -> EstimateResult | None:
        """The batch fit on every sample so far (None when the path is too short for any)."""
        with contextlib.suppress(DummyarmError):
            self.result = self.estimator.result() if self.cheap else self.estimator.estimate()
        return self.result
