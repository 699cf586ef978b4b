"""The offset line of one clock segment: the lower envelope of the delays, and each stamp's bound.

A sample's delay d = h - t is the clock offset plus a latency that is never negative, so the
offset is the lower envelope of d (the minimum-delay principle NTP's clock filter rests on). A
window contributes its second-lowest d (one sample cannot move it); the offset line is the highest
line under those window minima whose slope is a plausible drift: the linear program of Moon,
Skelly and Towsley (1999, "Estimation and removal of clock skew from network delay
measurements"). It has two unknowns, so it is solved exactly on the minima's lower convex hull
(an LP solver's answer is a vertex within its tolerance, 1e-7 s over the constraints, and its
call cost 20 x more). PING round trips remove the latency the envelope still carries.

A stamp's bound: the latency the envelope may still carry (half the longest round trip the latency
was taken from, else the transport's floor), plus the window minima's 99th-percentile distance
above the line (the wobble), plus what a drift error could add since the last window: the drift is
known to (2 x the wobble) / (the minima's span), at most `max_drift`.
"""

from __future__ import annotations

import itertools
import math
from collections import deque

import numpy as np

DRIFT_SPAN_S = 2.0  # device time the window minima must span before a drift is fitted
CLOCK_STEP_S = 2e-5  # the coarsest device clock step the bound allows for (micros(): 4 us)
_FLAT = 1e-4  # s per unit of slope: breaks ties between envelopes toward no drift (1 us at 1 %)

ROUND_TRIPS_KEPT = 32  # the latest round trips the latency estimate draws on


class Envelope:
    """The line under one segment's delays: fed accepted samples, it maps and bounds stamps.

    max_drift: the largest clock rate error believed (a fraction); latency_floor_s: the most the
    transport's minimum one-way delay may be, which one-way samples cannot see.
    """

    def __init__(self, *, max_drift: float, window_s: float, history: int, latency_floor_s: float) -> None:
        self.max_drift, self.window_s, self.latency_floor_s = max_drift, window_s, latency_floor_s
        self.minima: deque[tuple[float, float]] = deque(maxlen=history)  # (device time, delay)
        self._rtts: deque[tuple[float, float, float]] = deque(maxlen=ROUND_TRIPS_KEPT)
        self._rtts_added = 0
        self._latency_memo: tuple[tuple, tuple[float, float]] | None = None  # (its inputs, its value)
        self._window: list[tuple[float, float]] = []  # (d, device time) of the open window
        self._window_t0: float | None = None
        self._lowest: list[float] = []
        self.x_ref, self.a, self.b = 0.0, math.nan, 0.0
        self.wobble_s = math.inf
        self._drift_unc = max_drift  # how wrong the line's slope may be
        self.known_s = -math.inf  # device time of the last window minimum the line was fitted to

    @property
    def ready(self) -> bool:
        return not math.isnan(self.a)

    @property
    def fitted(self) -> bool:
        return not math.isinf(self.wobble_s)

    def line_s(self, t_s: float) -> float:
        return self.a + self.b * (t_s - self.x_ref)

    def to_host_ns(self, t_device_ns: int) -> int:
        """Host time of the device instant `t_device_ns`."""
        t = t_device_ns * 1e-9
        return t_device_ns + round((self.line_s(t) - self.latency_s()) * 1e9)

    # ---- round trips: the latency the envelope carries ----

    def observe_round_trip(self, t_host_send_ns: int, t_device_ns: int, t_host_recv_ns: int) -> None:
        rtt = (t_host_recv_ns - t_host_send_ns) * 1e-9
        if rtt >= 0:
            mid = 0.5 * (t_host_send_ns + t_host_recv_ns) * 1e-9 - t_device_ns * 1e-9
            self._rtts.append((t_device_ns * 1e-9, mid, rtt))
            self._rtts_added += 1

    def round_trips(self) -> list[tuple[float, float, float]]:
        """Round trips short enough to say something: a PONG that waited behind other frames
        (a backlog, a stalled reader) has a midpoint off by half its wait."""
        return [r for r in self._rtts if r[2] <= self.round_trip_limit_s]

    @property
    def round_trip_limit_s(self) -> float:
        """A longer round trip says less about the latency than the floor does."""
        return 3 * self.latency_floor_s

    def latency_s(self) -> float:
        """The one-way latency the envelope still carries, from the best round trips."""
        return self._latency()[0]

    def _latency(self) -> tuple[float, float]:
        """(the one-way latency the envelope still carries, how far a stamp may be off for it):
        a round trip's midpoint is off by at most half the round trip, and an estimate cut
        down to the best round trip by what was cut; without round trips, the transport's floor.

        Every sample asks twice (its host time and its bound), and the answer changes only with a
        round trip or a new line: kept until one of its inputs changes."""
        inputs = (self._rtts_added, self.latency_floor_s, self.x_ref, self.a, self.b)
        if self._latency_memo is None or self._latency_memo[0] != inputs:
            self._latency_memo = inputs, self._latency_now()
        return self._latency_memo[1]

    def _latency_now(self) -> tuple[float, float]:
        rtts = self.round_trips()
        if not rtts or not self.ready:
            return 0.0, self.latency_floor_s
        best = min(r[2] for r in rtts)
        used = [r for r in rtts if r[2] <= 1.5 * best + 1e-4]
        gap = float(np.median([self.line_s(t) - mid for t, mid, _ in used]))
        return min(best, max(0.0, gap)), max(r[2] for r in used) / 2 + max(0.0, gap - best)

    # ---- what the line says about a sample ----

    def tolerance_s(self, t_s: float) -> float:
        """How far below the envelope a genuine sample may fall (once `fitted`): the fit's wobble
        plus what a drift error of a tenth of the bound adds since the last window, plus 1 ms."""
        since = abs(t_s - (self.minima[-1][0] if self.minima else self.x_ref))
        return 1e-3 + 2 * self.wobble_s + 0.1 * self.max_drift * since

    def bound_s(self, t_s: float) -> float:
        """The error bound of a stamp at device time t_s placed by the line as it is now."""
        if not self.fitted:
            return math.inf
        ahead_s = max(0.0, t_s - self.known_s)
        return self._latency()[1] + self.wobble_s + self._drift_unc * ahead_s

    # ---- input ----

    def start(self, x_ref_s: float, floor_s: float, minima: list[tuple[float, float]]) -> None:
        """The line at a stream's open: flat on the recent floor, then fitted to the held samples'
        window minima; the windows are collected again as the samples are accepted."""
        self.x_ref, self.a, self.b = x_ref_s, floor_s, 0.0
        self.minima.extend(minima)
        if self.minima:
            self._fit()
        self.minima.clear()

    def lower_under(self, t_s: float, d_s: float) -> None:
        """Two samples came below the line, so the window minima it rests on all carried latency
        (a host loaded while the stream opened): they are dropped, and the line starts again flat
        under the delay d_s at t_s (the higher of the two), its slope unknown, as at a stream's
        open (a load that eased looks like a drift)."""
        self.a, self.x_ref, self.b = min(self.line_s(t_s), d_s), t_s, 0.0
        self.minima.clear()
        self._drift_unc = self.max_drift

    def add(self, d_s: float, t_s: float) -> None:
        """An accepted sample's delay at its device time."""
        if self._window_t0 is None:
            self._window_t0 = t_s
        elif t_s - self._window_t0 >= self.window_s:
            self._close_window()
            self._window_t0 = t_s
        self._window.append((d_s, t_s))
        if not self.fitted:  # before a fit: the second-lowest delay so far is the offset
            self._lowest = sorted((*self._lowest, d_s))[:2]
            if len(self._lowest) == 2 and self._lowest[1] < self.a:
                self.a, self.b = self._lowest[1], 0.0

    def _close_window(self) -> None:
        window, self._window = self._window, []
        if window:
            self.minima.append(window_minimum(window))
            self._fit()

    # ---- the fit ----

    def _fit(self) -> None:
        x = np.array([m[0] for m in self.minima])
        y = np.array([m[1] for m in self.minima])
        x_ref, y_ref = float(x[-1]), float(y.min())
        self.known_s = max(self.known_s, x_ref)
        if len(x) < 3 or x[-1] - x[0] < DRIFT_SPAN_S:
            # Over a short span a few late windows pass for a drift: no slope yet. A drift there
            # is would tilt the minima about the flat line, so their spread bounds it.
            a = y_ref if math.isnan(self.a) else min(y_ref, self.a)
            self.x_ref, self.a, self.b = x_ref, a, 0.0
            if len(x) >= 3:
                self.wobble_s = float(np.quantile(y - a, 0.99))
                self._drift_unc = self._slope_error(float(x[-1] - x[0]))
            return
        keep = np.ones(len(x), bool)
        for _ in range(2):  # the second pass without windows whose every sample came late
            a, b = self._envelope(x[keep] - x_ref, y[keep] - y_ref)
            residual = y - y_ref - (a + b * (x - x_ref))
            limit = max(1e-3, 5.0 * float(np.median(residual[keep])))
            if np.all(residual <= limit) or np.sum(residual <= limit) < 3:
                break
            keep = residual <= limit
        self.x_ref, self.a, self.b = x_ref, y_ref + a, b
        self.wobble_s = float(np.quantile(residual[keep], 0.99))
        self._drift_unc = self._slope_error(float(x[keep][-1] - x[keep][0]))

    def _slope_error(self, span_s: float) -> float:
        """How wrong a slope through minima that lie within the wobble of it over `span_s` can be."""
        if span_s <= 0:
            return self.max_drift
        return min(self.max_drift, (2 * self.wobble_s + CLOCK_STEP_S) / span_s)

    def _envelope(self, xc: np.ndarray, yc: np.ndarray) -> tuple[float, float]:
        """(a, b): the highest line a + b x under every point at their mean time, |b| within the
        drift bound; of lines as high, the flattest (each unit of slope costs `_FLAT` s).

        The line under the points highest at a time touches their lower convex hull along the
        edge spanning that time; the tie-break moves that time by `_FLAT` toward the slope's
        sign, and a slope past the bound pivots on the hull's vertex where it is crossed."""
        hull: list[tuple[float, float]] = []  # lower convex hull, left to right
        for x, y in sorted(zip(xc.tolist(), yc.tolist(), strict=True)):
            if hull and hull[-1][0] == x:
                continue  # the lower of two points at one time came first
            while len(hull) >= 2 and _turns_right(hull[-2], hull[-1], (x, y)):
                hull.pop()
            hull.append((x, y))
        mean_x = float(xc.mean())
        b = 0.0
        if len(hull) > 1:
            rising, falling = _hull_slope(hull, mean_x - _FLAT), _hull_slope(hull, mean_x + _FLAT)
            if rising > 0:
                b = min(rising, self.max_drift)
            elif falling < 0:
                b = max(falling, -self.max_drift)
        return min(y - b * x for x, y in hull), b


def _turns_right(p: tuple[float, float], q: tuple[float, float], r: tuple[float, float]) -> bool:
    """Whether q is on or above the chord p-r (so not a vertex of the lower hull)."""
    return (q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0]) <= 0


def _hull_slope(hull: list[tuple[float, float]], x: float) -> float:
    """The slope of the lower hull's edge spanning x (-inf before its first point, inf after)."""
    if x < hull[0][0]:
        return -math.inf
    for (x1, y1), (x2, y2) in itertools.pairwise(hull):
        if x <= x2:
            return (y2 - y1) / (x2 - x1)
    return math.inf


def window_minimum(window: list[tuple[float, float]]) -> tuple[float, float]:
    """A window's point on the envelope: its second-lowest delay (one sample cannot move it), at
    that sample's own device time (at the window's end, a drift would tilt it by a window)."""
    ranked = sorted(window)
    d_s, t_s = ranked[1] if len(ranked) > 1 else ranked[0]
    return t_s, d_s
