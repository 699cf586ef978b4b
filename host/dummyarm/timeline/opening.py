"""The opening hold: a stream's first samples (and a new segment's) wait until a line can be fitted.

Samples are held until the envelope stops falling (a backlog queued in the OS or the device drains
at line rate, so its delays shrink sample after sample) and those on the clock the stream now runs
on fill three windows. What was queued more than `step_s` above the recent floor ahead of the
first sample on it is the backlog, returned as such and never fitted; the rest are fitted first
and stamped after, so no stamp rests on an envelope not yet seen (`MAX_HOLD_S` bounds the wait).
"""

from __future__ import annotations

from typing import Generic, TypeVar

from dummyarm.timeline.envelope import window_minimum
from dummyarm.timeline.samples import Obs

T = TypeVar("T")

MAX_HOLD_S = 5.0  # the longest a stream's start is held for a fit (then stamped unbounded)
_MAX_HELD = 100_000  # samples held at most, whatever their times say


class OpeningHold(Generic[T]):
    """The samples held while a segment opens, and the test of when it may open."""

    def __init__(
        self, *, max_drift: float, step_s: float, window_s: float, settle_s: float, held: list[Obs[T]]
    ) -> None:
        self.max_drift, self.step_s, self.window_s, self.settle_s = max_drift, step_s, window_s, settle_s
        self.held = held
        self._next_fit_check_ns = 0

    def ready(self) -> bool:
        """Whether the envelope has settled and the present clock's samples can be fitted; never
        while a queue drains (the newest sample read early: `samples.read_early`), as a reader
        that stalled reads its backlog."""
        newest = self.held[-1]
        return newest.burst_t_ns == newest.t_ns and self._settled() and self._fittable()

    def _settled(self) -> bool:
        held = self.held
        span_s = (held[-1].h_ns - held[0].h_ns) * 1e-9
        if span_s < self.settle_s and len(held) < _MAX_HELD:
            return False
        cut = held[-1].h_ns - int(self.settle_s * 1e9)
        recent = [o.d_s for o in held if o.h_ns >= cut]
        older = [o.d_s for o in held if o.h_ns < cut]
        # A draining backlog lowers the envelope at nearly a second per second, and a reader that
        # stalled raises it by the stall (its first read of the backlog); a live stream's moves no
        # faster than its drift.
        fell_s = min(older) - min(recent) if older else 0.0
        drift_s = self.max_drift * span_s
        return -self.step_s - drift_s <= fell_s <= 1e-3 + drift_s or len(held) >= _MAX_HELD

    def _fittable(self) -> bool:
        """Whether the held samples on the stream's present clock make three windows to fit
        (checked every half window), or the hold has gone on for `MAX_HOLD_S`."""
        held = self.held
        if (held[-1].h_ns - held[0].h_ns) * 1e-9 >= MAX_HOLD_S or len(held) >= _MAX_HELD:
            return True
        if held[-1].h_ns < self._next_fit_check_ns:
            return False
        self._next_fit_check_ns = held[-1].h_ns + int(self.window_s * 0.5e9)
        return len(self.prefit_minima(held, self.recent_floor())) >= 3

    def recent_floor(self) -> float:
        """The second-lowest delay of the last `settle_s`: where the present clock's envelope is."""
        cut = self.held[-1].h_ns - int(self.settle_s * 1e9)
        recent = sorted(o.d_s for o in self.held if o.h_ns >= cut)
        return recent[1] if len(recent) > 1 else recent[0]

    def split_backlog(self, floor_s: float) -> tuple[list[Obs[T]], list[Obs[T]]]:
        """(backlog, live): a backlog drains ahead of the live stream; a sample late after the
        first one on the floor was delayed (a stalled reader) and is judged like any late one."""
        first_live = next(i for i, o in enumerate(self.held) if o.d_s - floor_s <= self.step_s)
        return self.held[:first_live], self.held[first_live:]

    def prefit_minima(self, held: list[Obs[T]], floor_s: float) -> list[tuple[float, float]]:
        """The window minima of `held` on the clock the stream now runs on: within
        `step_s` (and the drift since) of the recent floor, each later than the one before (not
        a backlog, a clock that stood still, a stale or a jumped stamp)."""
        minima: list[tuple[float, float]] = []
        t0, window, last_ns, t_end_ns = None, [], None, held[-1].t_ns
        for obs in held:
            drift_s = self.max_drift * abs(t_end_ns - obs.t_ns) * 1e-9
            off_floor = abs(obs.d_s - floor_s) > self.step_s + drift_s
            if off_floor or (last_ns is not None and obs.t_ns <= last_ns):
                continue
            last_ns = obs.t_ns
            t_s = obs.t_ns * 1e-9
            if t0 is not None and t_s - t0 >= self.window_s:
                minima.append(window_minimum(window))
                window, t0 = [], None
            t0 = t_s if t0 is None else t0
            window.append((obs.d_s, t_s))
        return minima
