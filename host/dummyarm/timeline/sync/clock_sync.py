"""Online estimate of host_time = f(device_time) for one device clock, robust to latency jitter.

Every frame's host receive time is its device time mapped to the host clock plus a latency that
is never negative (serialisation, USB polling, scheduling). Within a short window the frame that
arrived with the least delay sits closest to the true mapping, so each window contributes its
minimum of (host - device) (minimum-delay filtering, as NTP's clock filter and Lab Streaming
Layer's time correction do). A line through the minima of the last windows gives offset and
drift. That line still carries the smallest one-way latency; PING round trips, where the device
answers with its clock, remove it: the best round trips (least delay) put the device reading at
the midpoint of send and receive, and the mean gap between that midpoint and the line is the
latency the line includes.

Cost per observation: a comparison; once per window: a least-squares fit of a few dozen points.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, slots=True)
class SyncQuality:
    """How well the mapping is known, for a live status line and for meta.json."""

    offset_s: float  # host - device at the latest device time
    drift_ppm: float  # device clock rate against the host's, in ppm (positive: the device runs fast)
    spread_s: float  # robust spread of the window minima about the fitted line
    uncertainty_s: float  # standard error of a mapped time (fit, plus rtt/2 with pings); inf: no fit yet
    windows: int  # window minima in the fit
    round_trips: int
    min_round_trip_s: float | None

    def line(self) -> str:
        rtt = "-" if self.min_round_trip_s is None else f"{self.min_round_trip_s * 1e3:.2f} ms"
        return (
            f"offset {self.offset_s:+.6f} s  drift {self.drift_ppm:+.1f} ppm  "
            f"± {self.uncertainty_s * 1e3:.2f} ms  (spread {self.spread_s * 1e3:.2f} ms, rtt {rtt})"
        )


class ClockSync:
    """Feed (device_time, host_receive_time) per frame and optional round trips; map times.

    window_s: length of a minimum-filter window; history: windows kept in the sliding fit.
    """

    def __init__(self, window_s: float = 1.0, history: int = 30, round_trips: int = 32) -> None:
        self.window_s = window_s
        self._minima: deque[tuple[float, float]] = deque(maxlen=history)
        self._rtts: deque[tuple[float, float, float]] = deque(maxlen=round_trips)
        self._win_start: float | None = None
        self._win_min: tuple[float, float] | None = None
        self._x_ref = 0.0
        self._a = 0.0  # host - device at x_ref (one-way line)
        self._b = 0.0  # slope of (host - device) against device time
        self._spread = math.inf
        self._fit_se = math.inf
        self._latency = 0.0
        self._latency_known = False
        self._ready = False

    @property
    def ready(self) -> bool:
        return self._ready

    def observe(self, t_device_s: float, t_host_s: float) -> None:
        """One frame: its device timestamp and when the host received it."""
        d = t_host_s - t_device_s
        if self._win_start is None:
            self._win_start = t_device_s
        elif t_device_s - self._win_start >= self.window_s:
            if self._win_min is not None:
                self._minima.append(self._win_min)
                self._fit()
            self._win_start, self._win_min = t_device_s, None
        if self._win_min is None or d < self._win_min[1]:
            self._win_min = (t_device_s, d)
            if not self._minima:  # nothing fitted yet: the best point so far is the estimate
                self._x_ref, self._a, self._ready = t_device_s, d, True

    def observe_round_trip(self, t_host_send_s: float, t_device_s: float, t_host_recv_s: float) -> None:
        """One PING: host send time, the device's clock in the PONG, host receive time."""
        rtt = t_host_recv_s - t_host_send_s
        if rtt < 0:
            return
        self._rtts.append((t_device_s, 0.5 * (t_host_send_s + t_host_recv_s) - t_device_s, rtt))
        self._update_latency()

    def _fit(self) -> None:
        x = np.array([p[0] for p in self._minima])
        y = np.array([p[1] for p in self._minima])
        self._x_ref = float(x[-1])
        keep = np.ones(len(x), bool)
        for _ in range(2):  # refit without windows whose every frame came late (a burst)
            a, b = self._line(x[keep], y[keep])
            r = y - (a + b * (x - self._x_ref))
            mad = float(np.median(np.abs(r[keep] - np.median(r[keep])))) * 1.4826
            keep = r <= max(3 * mad, 1e-6)
            if keep.sum() < 2:
                keep[:] = True
                break
        a, b = self._line(x[keep], y[keep])
        r = y[keep] - (a + b * (x[keep] - self._x_ref))
        n = int(keep.sum())
        self._a, self._b = a, b
        self._spread = float(np.median(np.abs(r - np.median(r)))) * 1.4826 if n > 2 else math.inf
        self._fit_se = self._spread / math.sqrt(n) if n > 2 else math.inf
        self._update_latency()

    def _line(self, x: np.ndarray, y: np.ndarray) -> tuple[float, float]:
        if len(x) < 2 or np.ptp(x) <= 0:
            return float(np.min(y)), 0.0
        b, a = np.polyfit(x - self._x_ref, y, 1)
        return float(a), float(b)

    def _update_latency(self) -> None:
        if not self._rtts or not self._ready:
            return
        best = min(r[2] for r in self._rtts)
        gaps = [self._one_way(t) - d for t, d, rtt in self._rtts if rtt <= 1.5 * best + 1e-4]
        self._latency = float(np.median(gaps))
        self._latency_known = True

    def _one_way(self, t_device_s: float) -> float:
        return self._a + self._b * (t_device_s - self._x_ref)

    def to_host(self, t_device_s: float) -> float:
        """Host time (s) at which the device's clock read `t_device_s`."""
        return t_device_s + self._one_way(t_device_s) - self._latency

    def to_device(self, t_host_s: float) -> float:
        """Device time (s) when the host's clock read `t_host_s` (inverse of to_host)."""
        return (t_host_s - self._a + self._latency + self._b * self._x_ref) / (1.0 + self._b)

    def quality(self) -> SyncQuality:
        rtt = min((r[2] for r in self._rtts), default=None)
        # Without round trips the one-way latency floor stays in the mapping and is not
        # counted here; min_round_trip_s None says so.
        latency_se = rtt / 2 if (self._latency_known and rtt is not None) else 0.0
        return SyncQuality(
            offset_s=self._a - self._latency,
            drift_ppm=(1.0 / (1.0 + self._b) - 1.0) * 1e6,
            spread_s=self._spread,
            uncertainty_s=math.hypot(self._fit_se, latency_se),
            windows=len(self._minima),
            round_trips=len(self._rtts),
            min_round_trip_s=rtt,
        )
