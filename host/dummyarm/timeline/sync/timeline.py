"""One device clock placed on the host's timeline, sample by sample, with every sample judged.

Each sample carries the device's clock at the instant it was taken (t) and the host time it was
received (h). Its delay d = h - t is the clock offset plus a latency that is never negative, so
the offset is the lower envelope of d (the minimum-delay principle NTP's clock filter rests on).
A window contributes its second-lowest d (one sample cannot move it); the offset line is the
highest line under those window minima whose slope is a plausible drift: the linear program of
Moon, Skelly and Towsley (1999, "Estimation and removal of clock skew from network delay
measurements"), solved by scipy's HiGHS. Late samples (queued, a backlog at open) sit above the
envelope and cannot pull it up; every sample is judged against it before it may enter:

- t not after the last accepted t (repeated, as a controller waiting for MONITORING_READY
  sends; backwards, as a stale or replayed datagram of an earlier session is), or a counter
  that does not advance: quarantined;
- d below the line by more than the model's tolerance (a stamp from the future: a jumped
  clock, a flipped bit): quarantined;
- d above the line by more than `step_s`: held, and placed by the model as soon as a sample on
  the model follows (it was only delayed);
- a run of held or refused samples that agree with each other while the old clock has gone
  silent for `confirm_s` is a real jump (a device reset, a controller restart, a clock that
  stood still and ran on): a new segment begins;
- while the stream opens (and when a segment begins), samples are held until the envelope stops
  falling (a backlog drains at line rate, so its delays shrink sample after sample) and those
  on the clock it now runs on fill three windows; those queued more than `step_s` are the
  backlog, returned as such and never fitted. The rest are fitted first and stamped after, so
  no stamp rests on an envelope not yet seen (MAX_HOLD_S bounds the wait).

Each stamp comes with a bound on its error (`Placed.bound_s`): the latency the envelope may
still carry (half the longest round trip the latency was taken from, else the transport's
floor), plus the window minima's 99th-percentile distance above the line, plus what a drift
error could add since the last window: the drift is known to (2 x that distance) / (the minima's
span), at most `max_drift_ppm`. `quality().uncertainty_s` is the 99th percentile of the bounds
stated so far.

A sample is released only once the next one agrees with it (one sample of look-ahead), so a
stamp that disagrees with both neighbours is the one quarantined, not the good one after it.

(Longer than the usual 300 lines: the judging, the opening hold, the segments and the fit share
one state — the last accepted sample, the pending one, the line — and split they would each
reach into the others.)
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Generic, TypeVar

import numpy as np
from scipy.optimize import linprog

from dummyarm.timeline.sync.bounds import BoundTally

T = TypeVar("T")

OK, QUARANTINED, BACKLOG = "ok", "quarantined", "backlog"
_LATE = "received late by"
DRIFT_SPAN_S = 2.0  # device time the window minima must span before a drift is fitted
MAX_HOLD_S = 5.0  # the longest a stream's start is held for a fit (then stamped unbounded)
CLOCK_STEP_S = 2e-5  # the coarsest device clock step the bound allows for (micros(): 4 us)
_FLAT = 1e-4  # s per unit of slope: breaks ties between envelopes toward no drift (1 us at 1 %)


@dataclass(frozen=True, slots=True)
class Placed(Generic[T]):
    """A sample's fate: `stamp_ns` is the host time of its device instant (None unless OK)."""

    item: T
    verdict: str  # OK, QUARANTINED or BACKLOG
    stamp_ns: int | None
    t_recv_ns: int
    reason: str = ""
    segment: int = 0
    bound_s: float = math.inf  # the stamp's error is within this (OK samples)


@dataclass(frozen=True, slots=True)
class TimelineQuality:
    """How well the mapping is known, for the status line and meta.json."""

    offset_s: float  # host - device at the latest window
    drift_ppm: float  # positive: the device's clock runs fast against the host's
    uncertainty_s: float  # bound that holds for >= 99 % of the stamps so far; inf: none yet
    uncertainty_now_s: float  # the bound of a stamp placed now; inf: no fit yet
    uncertainty_max_s: float  # the largest bound any stamp had
    windows: int
    segments: int
    round_trips: int  # used now (of the last 32 measured)
    round_trips_measured: int  # every PONG the host timed
    round_trips_rejected: int  # measured, not used: longer than round_trip_limit_s, or negative
    round_trip_limit_s: float  # a longer round trip says less than the latency floor
    min_round_trip_s: float | None


@dataclass(slots=True)
class _Obs(Generic[T]):
    item: T
    t_ns: int  # device clock
    h_ns: int  # host receive time
    counter: int | None
    reason: str = ""

    @property
    def d_s(self) -> float:
        return (self.h_ns - self.t_ns) * 1e-9


class DeviceTimeline(Generic[T]):
    """Judge and stamp one device clock's samples; `feed` returns those whose fate is settled.

    max_drift_ppm: the largest clock rate error believed (a Mega's resonator: ~0.5 %);
    step_s: lag beyond which a sample is held until what follows shows a delay or a clock that
    stepped back; confirm_s: host time a run of jumped samples must go on, the old clock silent,
    to be taken as a new segment; counter_mod: the
    modulus of the device's sequence counter (None: it has none); latency_floor_s: the most the
    transport's minimum one-way delay may be, which one-way samples cannot see and the bound
    then includes (round trips measure it instead).
    """

    def __init__(
        self,
        *,
        max_drift_ppm: float = 10_000.0,
        step_s: float = 0.02,
        confirm_s: float = 0.3,
        window_s: float = 0.25,
        history: int = 80,
        settle_s: float = 0.3,
        counter_mod: int | None = None,
        latency_floor_s: float = 1e-3,
    ) -> None:
        self.latency_floor_s = latency_floor_s
        self.max_drift = max_drift_ppm * 1e-6
        self.step_s, self.confirm_s = step_s, confirm_s
        self.window_s, self.settle_s = window_s, settle_s
        self.bounds = BoundTally()
        self.counter_mod = counter_mod
        self.segments = 0  # segments begun after the first
        self._minima: deque[tuple[float, float]] = deque(maxlen=history)
        self._rtts: deque[tuple[float, float, float]] = deque(maxlen=32)
        self.round_trips_measured = self.round_trips_rejected = 0
        self._new_segment(opening=True)

    # ---- state ----

    def _new_segment(self, opening: bool) -> None:
        self._minima.clear()
        self._window: list[tuple[float, float]] = []  # (d, device time) of the open window
        self._window_t0: float | None = None
        self._lowest: list[float] = []
        self._x_ref, self._a, self._b = 0.0, math.nan, 0.0
        self._wobble_s = math.inf
        self._drift_unc = self.max_drift  # how wrong the line's slope may be
        self._known_s = -math.inf  # device time of the last window minimum the line was fitted to
        self._opening = opening  # holding samples until the envelope stops falling
        self._next_fit_check_ns = 0
        self._held: list[_Obs[T]] = []
        self._last: _Obs[T] | None = None  # last accepted
        self._pending: _Obs[T] | None = None  # look-ahead: waits for its successor
        self._jumped: list[_Obs[T]] = []  # candidates for a new segment

    @property
    def ready(self) -> bool:
        return not math.isnan(self._a)

    def _line_s(self, t_s: float) -> float:
        return self._a + self._b * (t_s - self._x_ref)

    def to_host_ns(self, t_device_ns: int) -> int:
        """Host time of the device instant `t_device_ns` (the segment's mapping)."""
        t = t_device_ns * 1e-9
        return t_device_ns + round((self._line_s(t) - self._latency_s()) * 1e9)

    def _round_trips(self) -> list[tuple[float, float, float]]:
        """Round trips short enough to say something: a PONG that waited behind other frames
        (a backlog, a stalled reader) has a midpoint off by half its wait."""
        return [r for r in self._rtts if r[2] <= self.round_trip_limit_s]

    @property
    def round_trip_limit_s(self) -> float:
        return 3 * self.latency_floor_s

    def _latency_s(self) -> float:
        """The one-way latency the envelope still carries, from the best round trips."""
        return self._latency()[0]

    def _latency(self) -> tuple[float, float]:
        """(the one-way latency the envelope still carries, how far a stamp may be off for it):
        a round trip's midpoint is off by at most half the round trip, and an estimate cut
        down to the best round trip by what was cut; without round trips, the transport's floor."""
        rtts = self._round_trips()
        if not rtts or not self.ready:
            return 0.0, self.latency_floor_s
        best = min(r[2] for r in rtts)
        used = [r for r in rtts if r[2] <= 1.5 * best + 1e-4]
        gap = float(np.median([self._line_s(t) - mid for t, mid, _ in used]))
        return min(best, max(0.0, gap)), max(r[2] for r in used) / 2 + max(0.0, gap - best)

    def _tolerance_s(self, t_s: float) -> float:
        """How far below the envelope a genuine sample may fall: the fit's wobble plus what a
        drift error of a tenth of the bound adds since the last window, plus 1 ms; `step_s`
        until the segment has a fit."""
        if math.isinf(self._wobble_s):  # no fit yet: the first floor may still carry latency
            return self.step_s
        since = abs(t_s - (self._minima[-1][0] if self._minima else self._x_ref))
        return 1e-3 + 2 * self._wobble_s + 0.1 * self.max_drift * since

    # ---- input ----

    def observe_round_trip(self, t_host_send_ns: int, t_device_ns: int, t_host_recv_ns: int) -> None:
        """A PING answered with the device's clock: it removes the latency one-way samples carry."""
        rtt = (t_host_recv_ns - t_host_send_ns) * 1e-9
        self.round_trips_measured += 1
        if not 0 <= rtt <= self.round_trip_limit_s:
            self.round_trips_rejected += 1
        if rtt >= 0:
            mid = 0.5 * (t_host_send_ns + t_host_recv_ns) * 1e-9 - t_device_ns * 1e-9
            self._rtts.append((t_device_ns * 1e-9, mid, rtt))

    def feed(self, item: T, t_device_ns: int, t_recv_ns: int, counter: int | None = None) -> list[Placed[T]]:
        """Judge one sample; returns the samples (this one or earlier) whose fate is now settled."""
        obs = _Obs(item, t_device_ns, t_recv_ns, counter)
        out: list[Placed[T]] = []
        if self._opening:
            self._held.append(obs)
            if self._settled() and self._fittable():
                self._open(out)
            return out
        problem = self._judge(obs)
        if problem is None:
            self._refute(out)
            self._advance(obs, out)
            return out
        obs.reason = problem
        if self._jumped and not self._agrees(self._jumped[-1], obs):
            self._refute(out)
        self._jumped.append(obs)
        run = self._jumped
        if len(run) >= 3 and (run[-1].h_ns - run[0].h_ns) * 1e-9 >= self.confirm_s:
            self._begin_segment(out)
        return out

    def _refute(self, out: list[Placed[T]]) -> None:
        """A sample on the model came: the run held since was no jump. Late ones were only
        delayed and are placed by the model; the others are quarantined."""
        run, self._jumped = self._jumped, []
        for obs in run:
            if obs.reason.startswith(_LATE):
                self._advance(obs, out)
            else:
                out.append(self._quarantine(obs, obs.reason))

    def flush(self) -> list[Placed[T]]:
        """The end of the stream: settle what is held (a lone pending sample is accepted)."""
        out: list[Placed[T]] = []
        if self._opening and self._held:
            self._open(out)
        if self._pending is not None:
            self._accept(self._pending, out)
            self._pending = None
        out.extend(self._quarantine(j, j.reason) for j in self._jumped)
        self._jumped.clear()
        return out

    # ---- judging ----

    def _judge(self, obs: _Obs[T]) -> str | None:
        """Why `obs` cannot follow the last accepted sample on this clock, or None."""
        ref = self._last
        if ref is not None:
            if obs.t_ns == ref.t_ns:
                return "repeated device timestamp"
            if obs.t_ns < ref.t_ns:
                return f"device timestamp went back {(ref.t_ns - obs.t_ns) * 1e-9:.6g} s"
            if not self._counter_advances(ref, obs):
                return "sequence counter did not advance"
        offset = obs.d_s - self._line_s(obs.t_ns * 1e-9)
        if offset < -self._tolerance_s(obs.t_ns * 1e-9):
            return f"device timestamp {-offset:.6g} s ahead of the clock model"
        if offset > self.step_s:  # held: delayed, or the clock stepped back (decided by what follows)
            return f"{_LATE} {offset:.6g} s"
        return None

    def _counter_advances(self, a: _Obs[T], b: _Obs[T]) -> bool:
        if self.counter_mod is None or a.counter is None or b.counter is None:
            return True
        step = (b.counter - a.counter) % self.counter_mod
        return 0 < step < self.counter_mod // 2

    def _agrees(self, a: _Obs[T], b: _Obs[T]) -> bool:
        """Whether b continues a's clock: later, and its delay within the jitter a live stream has."""
        return b.t_ns > a.t_ns and abs(b.d_s - a.d_s) <= self.step_s and self._counter_advances(a, b)

    def _advance(self, obs: _Obs[T], out: list[Placed[T]]) -> None:
        """Look-ahead: the pending sample is accepted once a successor that passed the gates
        comes after it; one that follows the last accepted but not the pending one shows the
        pending one disagreeing with both neighbours."""
        pending, self._pending = self._pending, obs
        if pending is None:
            return
        if obs.t_ns > pending.t_ns and self._counter_advances(pending, obs):
            self._accept(pending, out)
        elif obs.t_ns == pending.t_ns:
            out.append(self._quarantine(pending, "repeated device timestamp"))
        else:
            out.append(self._quarantine(pending, "device timestamp disagrees with both neighbours"))

    # ---- the opening hold ----

    def _settled(self) -> bool:
        held = self._held
        span_s = (held[-1].h_ns - held[0].h_ns) * 1e-9
        if span_s < self.settle_s and len(held) < 100_000:
            return False
        cut = held[-1].h_ns - int(self.settle_s * 1e9)
        recent = [o.d_s for o in held if o.h_ns >= cut]
        older = [o.d_s for o in held if o.h_ns < cut]
        # A draining backlog lowers the envelope at nearly a second per second; a live stream's
        # moves no faster than its drift.
        fell_s = min(older) - min(recent) if older else 0.0
        return fell_s <= 1e-3 + self.max_drift * span_s or len(held) >= 100_000

    def _fittable(self) -> bool:
        """Whether the held samples on the stream's present clock make three windows to fit
        (checked every half window), or the hold has gone on for `MAX_HOLD_S`."""
        held = self._held
        if (held[-1].h_ns - held[0].h_ns) * 1e-9 >= MAX_HOLD_S or len(held) >= 100_000:
            return True
        if held[-1].h_ns < self._next_fit_check_ns:
            return False
        self._next_fit_check_ns = held[-1].h_ns + int(self.window_s * 0.5e9)
        return len(self._prefit_minima(held, self._recent_floor(held))) >= 3

    def _recent_floor(self, held: list[_Obs[T]]) -> float:
        cut = held[-1].h_ns - int(self.settle_s * 1e9)
        recent = sorted(o.d_s for o in held if o.h_ns >= cut)
        return recent[1] if len(recent) > 1 else recent[0]

    def _open(self, out: list[Placed[T]]) -> None:
        held, self._held, self._opening = self._held, [], False
        floor = self._recent_floor(held)
        self._x_ref, self._a, self._b = held[-1].t_ns * 1e-9, floor, 0.0
        live = []
        for obs in held:
            if obs.d_s - floor > self.step_s:
                out.append(Placed(obs.item, BACKLOG, None, obs.h_ns, "queued before the stream was read"))
            else:
                live.append(obs)
        # Fitted before any of them is stamped; the windows are collected again as they are accepted.
        self._minima.extend(self._prefit_minima(live, floor))
        if self._minima:
            self._fit()
        self._minima.clear()
        for obs in live:
            problem = self._judge(obs)
            if problem is None:
                self._advance(obs, out)
            else:
                out.append(self._quarantine(obs, problem))

    def _prefit_minima(self, held: list[_Obs[T]], floor_s: float) -> list[tuple[float, float]]:
        """The window minima of the held samples on the clock the stream now runs on: within
        `step_s` (and the drift since) of the recent floor, each later than the one before (not
        a backlog, a clock that stood still, a stale or a jumped stamp)."""
        minima: list[tuple[float, float]] = []
        t0, window, last_ns, t_end_ns = None, [], None, held[-1].t_ns
        for obs in held:
            drift_s = self.max_drift * abs(t_end_ns - obs.t_ns) * 1e-9
            if abs(obs.d_s - floor_s) > self.step_s + drift_s or (
                last_ns is not None and obs.t_ns <= last_ns
            ):
                continue
            last_ns = obs.t_ns
            t_s = obs.t_ns * 1e-9
            if t0 is not None and t_s - t0 >= self.window_s:
                minima.append(_window_minimum(window))
                window, t0 = [], None
            t0 = t_s if t0 is None else t0
            window.append((obs.d_s, t_s))
        return minima

    def _begin_segment(self, out: list[Placed[T]]) -> None:
        """A real jump: the run that showed it opens the new segment like a stream opens (held
        until settled and fitted)."""
        run = self._jumped
        self._jumped = []
        if self._pending is not None:
            self._accept(self._pending, out)
        self.segments += 1
        self._new_segment(opening=True)
        self._rtts.clear()  # round trips of the old clock say nothing about the new one
        self._held = run
        if self._settled() and self._fittable():
            self._open(out)

    # ---- accepted samples and the fit ----

    def _accept(self, obs: _Obs[T], out: list[Placed[T]]) -> None:
        self._last = obs
        t_s = obs.t_ns * 1e-9
        if self._window_t0 is None:
            self._window_t0 = t_s
        elif t_s - self._window_t0 >= self.window_s:
            self._close_window()
            self._window_t0 = t_s
        self._window.append((obs.d_s, t_s))
        if math.isinf(self._wobble_s):  # before a fit: the second-lowest delay so far is the offset
            self._lowest = sorted((*self._lowest, obs.d_s))[:2]
            if len(self._lowest) == 2 and self._lowest[1] < self._a:
                self._a, self._b = self._lowest[1], 0.0
        bound_s = self._bound_s(t_s)
        self.bounds.add(bound_s)
        out.append(Placed(obs.item, OK, self.to_host_ns(obs.t_ns), obs.h_ns, "", self.segments, bound_s))

    def _close_window(self) -> None:
        window, self._window = self._window, []
        if window:
            self._minima.append(_window_minimum(window))
            self._fit()

    def _fit(self) -> None:
        x = np.array([m[0] for m in self._minima])
        y = np.array([m[1] for m in self._minima])
        x_ref, y_ref = float(x[-1]), float(y.min())
        self._known_s = max(self._known_s, x_ref)
        if len(x) < 3 or x[-1] - x[0] < DRIFT_SPAN_S:
            # Over a short span a few late windows pass for a drift: no slope yet. A drift there
            # is would tilt the minima about the flat line, so their spread bounds it.
            a = y_ref if math.isnan(self._a) else min(y_ref, self._a)
            self._x_ref, self._a, self._b = x_ref, a, 0.0
            if len(x) >= 3:
                self._wobble_s = float(np.quantile(y - a, 0.99))
                self._drift_unc = self._slope_error(float(x[-1] - x[0]))
            return
        keep = np.ones(len(x), bool)
        for _ in range(2):  # the second pass without windows whose every sample came late
            fit = self._envelope(x[keep] - x_ref, y[keep] - y_ref)
            if fit is None:
                return
            a, b = fit
            residual = y - y_ref - (a + b * (x - x_ref))
            limit = max(1e-3, 5.0 * float(np.median(residual[keep])))
            if np.all(residual <= limit) or np.sum(residual <= limit) < 3:
                break
            keep = residual <= limit
        self._x_ref, self._a, self._b = x_ref, y_ref + a, b
        self._wobble_s = float(np.quantile(residual[keep], 0.99))
        self._drift_unc = self._slope_error(float(x[keep][-1] - x[keep][0]))

    def _slope_error(self, span_s: float) -> float:
        """How wrong a slope through minima that lie within the wobble of it over `span_s` can be."""
        if span_s <= 0:
            return self.max_drift
        return min(self.max_drift, (2 * self._wobble_s + CLOCK_STEP_S) / span_s)

    def _bound_s(self, t_s: float) -> float:
        """The error bound of a stamp at device time t_s placed by the line as it is now."""
        if math.isinf(self._wobble_s):
            return math.inf
        ahead_s = max(0.0, t_s - self._known_s)
        return self._latency()[1] + self._wobble_s + self._drift_unc * ahead_s

    def _envelope(self, xc: np.ndarray, yc: np.ndarray) -> tuple[float, float] | None:
        """The highest line under every point at their mean time, slope within the drift bound;
        of lines as high, the flattest (variables a, b+, b-; b = b+ - b-)."""
        n = len(xc)
        res = linprog(
            c=[-1.0, -float(xc.mean()) + _FLAT, float(xc.mean()) + _FLAT],
            A_ub=np.column_stack([np.ones(n), xc, -xc]),
            b_ub=yc,
            bounds=[(None, None), (0.0, self.max_drift), (0.0, self.max_drift)],
            method="highs",
        )
        if not res.success:
            return None
        return float(res.x[0]), float(res.x[1] - res.x[2])

    def _quarantine(self, obs: _Obs[T], reason: str) -> Placed[T]:
        return Placed(obs.item, QUARANTINED, None, obs.h_ns, reason, self.segments)

    def quality(self) -> TimelineQuality:
        rtt = min((r[2] for r in self._round_trips()), default=None)
        last_s = self._last.t_ns * 1e-9 if self._last is not None else self._known_s
        return TimelineQuality(
            offset_s=(self._a - self._latency_s()) if self.ready else math.nan,
            drift_ppm=(1.0 / (1.0 + self._b) - 1.0) * 1e6,
            uncertainty_s=self.bounds.quantile_s(0.99),
            uncertainty_now_s=self._bound_s(last_s),
            uncertainty_max_s=self.bounds.max_s if self.bounds.n else math.inf,
            windows=len(self._minima),
            segments=self.segments,
            round_trips=len(self._round_trips()),
            round_trips_measured=self.round_trips_measured,
            round_trips_rejected=self.round_trips_rejected,
            round_trip_limit_s=self.round_trip_limit_s,
            min_round_trip_s=rtt,
        )


def _window_minimum(window: list[tuple[float, float]]) -> tuple[float, float]:
    """A window's point on the envelope: its second-lowest delay (one sample cannot move it), at
    that sample's own device time (at the window's end, a drift would tilt it by a window)."""
    ranked = sorted(window)
    d_s, t_s = ranked[1] if len(ranked) > 1 else ranked[0]
    return t_s, d_s
