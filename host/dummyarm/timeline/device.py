"""One device clock placed on the host's timeline, sample by sample, with every sample judged.

Each sample carries the device's clock at the instant it was taken (t) and the host time it was
received (h). The offset line under their delays h - t (`envelope.Envelope`) maps t to host time;
late samples (queued, a backlog at open) sit above it and cannot pull it up. Every sample is
judged against it before it may enter:

- t not after the last accepted t (repeated, as a controller waiting for MONITORING_READY
  sends; backwards, as a stale or replayed datagram of an earlier session is), or a counter
  that does not advance: quarantined;
- d below the line by more than `step_s` (a stamp from the future: a jumped clock, a flipped
  bit): quarantined; below it by more than the model's tolerance but at most `step_s`: held for
  a window, in which a second sample below the line shows that the line rests on delays that
  all carried latency (a host loaded while the stream opened) and lowers it; without one,
  quarantined (one sample cannot move the line);
- d above the line by more than `step_s`: held, and placed by the model as soon as a sample on
  the model follows, or the stream ends (it was only delayed);
- a run of held or refused samples that agree with each other while the old clock has gone
  silent for `confirm_s` is a real jump (a device reset, a controller restart, a clock that
  stood still and ran on): a new segment begins;
- while the stream opens (and when a segment begins), samples are held (`opening.OpeningHold`)
  until a line can be fitted to them; a backlog among them is returned as such, never fitted;
- a run of early reads (`samples.read_early`: one read of several samples, or a reader that
  stalled draining its port) carries the reader's delays: those sampled more than `step_s` after
  the run's first make no window minimum, and while it goes on the opening does not end and no
  segment begins.

A sample is released only once the next one agrees with it (one sample of look-ahead), so a
stamp that disagrees with both neighbours is the one quarantined, not the good one after it.
Each stamp comes with a bound on its error (`Placed.bound_s`, from the envelope);
`quality().uncertainty_s` is the 99th percentile of the bounds stated so far.
"""

from __future__ import annotations

from typing import Generic, TypeVar

from dummyarm.timeline.bounds import BoundTally
from dummyarm.timeline.envelope import Envelope
from dummyarm.timeline.opening import OpeningHold
from dummyarm.timeline.samples import (
    BACKLOG,
    BELOW,
    LATE,
    OK,
    QUARANTINED,
    Obs,
    Placed,
    TimelineQuality,
    read_early,
)

T = TypeVar("T")


class DeviceTimeline(Generic[T]):
    """Judge and stamp one device clock's samples; `feed` returns those whose fate is settled.

    max_drift_ppm: the largest clock rate error believed (a Mega's resonator: ~0.5 %);
    step_s: lag beyond which a sample is held until what follows shows a delay or a clock that
    stepped back; confirm_s: host time a run of jumped samples must go on, the old clock silent,
    to be taken as a new segment; counter_mod: the
    modulus of the device's sequence counter (None: it has none); latency_floor_s: the most the
    transport's minimum one-way delay may be, which one-way samples cannot see and the bound
    then includes (round trips measure it instead); round_trip_wait_s: how long a segment's
    opening waits for a round trip (a stream that answers PINGs), so that its first stamps do not
    rest on `latency_floor_s`, which a device's own pipeline (its conversions, the frame on the
    wire) may exceed.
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
        round_trip_wait_s: float = 0.0,
    ) -> None:
        self.latency_floor_s, self.round_trip_wait_s = latency_floor_s, round_trip_wait_s
        self.max_drift = max_drift_ppm * 1e-6
        self.step_s, self.confirm_s = step_s, confirm_s
        self.window_s, self.settle_s, self.history = window_s, settle_s, history
        self.bounds = BoundTally()
        self.counter_mod = counter_mod
        self.segments = 0  # segments begun after the first
        self.round_trips_measured = self.round_trips_rejected = 0
        self._fed: Obs[T] | None = None  # the last sample fed, of any fate
        self._new_segment([])

    def _new_segment(self, held: list[Obs[T]]) -> None:
        """Everything a segment has of its own: a fresh line (round trips of an old clock say
        nothing about the new one), the opening hold with `held` in it, no samples accepted."""
        self.envelope = Envelope(
            max_drift=self.max_drift,
            window_s=self.window_s,
            history=self.history,
            latency_floor_s=self.latency_floor_s,
        )
        self._hold: OpeningHold[T] | None = OpeningHold(
            max_drift=self.max_drift,
            step_s=self.step_s,
            window_s=self.window_s,
            settle_s=self.settle_s,
            held=held,
        )
        self._last: Obs[T] | None = None  # last accepted
        self._pending: Obs[T] | None = None  # look-ahead: waits for its successor
        self._jumped: list[Obs[T]] = []  # held or refused: candidates for a new segment
        self._below: list[Obs[T]] = []  # a sample below the line, and those after it: wait for a second

    @property
    def ready(self) -> bool:
        return self.envelope.ready

    def to_host_ns(self, t_device_ns: int) -> int:
        """Host time of the device instant `t_device_ns` (the segment's mapping)."""
        return self.envelope.to_host_ns(t_device_ns)

    # ---- input ----

    def observe_round_trip(self, t_host_send_ns: int, t_device_ns: int, t_host_recv_ns: int) -> None:
        """A PING answered with the device's clock: it removes the latency one-way samples carry."""
        rtt_s = (t_host_recv_ns - t_host_send_ns) * 1e-9
        self.round_trips_measured += 1
        if not 0 <= rtt_s <= self.envelope.round_trip_limit_s:
            self.round_trips_rejected += 1
        self.envelope.observe_round_trip(t_host_send_ns, t_device_ns, t_host_recv_ns)

    def feed(self, item: T, t_device_ns: int, t_recv_ns: int, counter: int | None = None) -> list[Placed[T]]:
        """Judge one sample; returns the samples (this one or earlier) whose fate is now settled."""
        out: list[Placed[T]] = []
        obs, prev = Obs(item, t_device_ns, t_recv_ns, counter, burst_t_ns=t_device_ns), self._fed
        if prev is not None and read_early(obs.t_ns, obs.h_ns, prev.t_ns, prev.h_ns):
            obs.burst_t_ns = prev.burst_t_ns
        self._fed = obs
        self._take(obs, out)
        return out

    def _take(self, obs: Obs[T], out: list[Placed[T]]) -> None:
        if self._hold is not None:
            self._hold.held.append(obs)
            if self._latency_seen() and self._hold.ready():
                self._open(self._hold, out)
            return
        if self._below:
            self._below.append(obs)
            self._settle_below(out)
            return
        problem = self._judge(obs)
        if problem is not None and problem.startswith(BELOW):
            self._below = [obs]
        else:
            self._place(obs, problem, out)

    def _place(self, obs: Obs[T], problem: str | None, out: list[Placed[T]]) -> None:
        if problem is None:
            self._refute(out)
            self._advance(obs, out)
            return
        obs.reason = problem
        if self._jumped and not self._agrees(self._jumped[-1], obs):
            self._refute(out)
        self._jumped.append(obs)
        run = self._jumped
        # not while a queue drains (the newest read early): a stalled reader's backlog, however
        # long it takes to read, continues the old clock; the old clock was not silent
        draining = obs.burst_t_ns != obs.t_ns
        if len(run) >= 3 and not draining and (run[-1].h_ns - run[0].h_ns) * 1e-9 >= self.confirm_s:
            self._begin_segment(out)

    def _settle_below(self, out: list[Placed[T]], *, ended: bool = False) -> None:
        """A sample below the line waits, with what follows it, for a window: another one below
        the line on the same clock within it lowers the line to the higher of the two (their
        second-lowest delay, as a window minimum does), and all are judged again in order; none
        (or the stream's end), and it alone is quarantined. No latency is negative, so such a pair
        shows the delays the line rests on all carried latency (a host loaded while the stream
        opened); a lone stamp from the future (a flipped bit) cannot move the line."""
        first, newest = self._below[0], self._below[-1]
        if newest is not first and -self.step_s <= self._offset_s(newest) < 0 and self._agrees(first, newest):
            higher = max(first, newest, key=self._offset_s)
            self.envelope.lower_under(higher.t_ns * 1e-9, higher.d_s)
        elif not ended and (newest.h_ns - first.h_ns) * 1e-9 < self.window_s:
            return
        else:
            self._below.pop(0)
            ahead_s = -self._offset_s(first)
            self._place(first, f"device timestamp {ahead_s:.6g} s ahead of the clock model", out)
        waiting, self._below = self._below, []
        for obs in waiting:
            self._take(obs, out)

    def _refute(self, out: list[Placed[T]]) -> None:
        """A sample on the model came: the run held since was no jump. Late ones were only
        delayed and are placed by the model; the others are quarantined."""
        run, self._jumped = self._jumped, []
        for obs in run:
            if obs.reason.startswith(LATE):
                self._advance(obs, out)
            else:
                out.append(self._quarantine(obs, obs.reason))

    def flush(self) -> list[Placed[T]]:
        """The end of the stream: settle what is held (a lone pending sample is accepted, a late
        one placed by the model: a jump would have had to run on for `confirm_s`)."""
        out: list[Placed[T]] = []
        if self._hold is not None and self._hold.held:
            self._open(self._hold, out)
        while self._below:
            self._settle_below(out, ended=True)
        self._refute(out)  # nothing follows: late samples are placed, the rest quarantined
        if self._pending is not None:
            self._accept(self._pending, out)
            self._pending = None
        return out

    def _latency_seen(self) -> bool:
        """Whether the opening may end as far as the latency goes: a usable round trip came, or
        none is awaited any longer."""
        if self.envelope.round_trips() or self._hold is None:
            return True
        held = self._hold.held
        return (held[-1].h_ns - held[0].h_ns) * 1e-9 >= self.round_trip_wait_s

    # ---- judging ----

    def _judge(self, obs: Obs[T]) -> str | None:
        """Why `obs` cannot follow the last accepted sample on this clock, or None."""
        ref = self._last
        if ref is not None:
            if obs.t_ns == ref.t_ns:
                return "repeated device timestamp"
            if obs.t_ns < ref.t_ns:
                return f"device timestamp went back {(ref.t_ns - obs.t_ns) * 1e-9:.6g} s"
            if not self._counter_advances(ref, obs):
                return "sequence counter did not advance"
        offset = self._offset_s(obs)
        if offset < -self.step_s:
            return f"device timestamp {-offset:.6g} s ahead of the clock model"
        if self._is_below(obs):
            return f"{BELOW} {-offset:.6g} s"
        if offset > self.step_s:  # held: delayed, or the clock stepped back (decided by what follows)
            return f"{LATE} {offset:.6g} s"
        return None

    def _is_below(self, obs: Obs[T]) -> bool:
        """Below the line by more than the fit's tolerance, and by no more than `step_s` (before
        a fit the first floor may still carry latency: only `step_s` is certain)."""
        offset = self._offset_s(obs)
        return self.envelope.fitted and -self.step_s <= offset < -self.envelope.tolerance_s(obs.t_ns * 1e-9)

    def _offset_s(self, obs: Obs[T]) -> float:
        """How far the sample's delay is above the line (negative: below it)."""
        return obs.d_s - self.envelope.line_s(obs.t_ns * 1e-9)

    def _counter_advances(self, a: Obs[T], b: Obs[T]) -> bool:
        if self.counter_mod is None or a.counter is None or b.counter is None:
            return True
        step = (b.counter - a.counter) % self.counter_mod
        return 0 < step < self.counter_mod // 2

    def _agrees(self, a: Obs[T], b: Obs[T]) -> bool:
        """Whether b continues a's clock: later, and its delay within the jitter a live stream has."""
        return b.t_ns > a.t_ns and abs(b.d_s - a.d_s) <= self.step_s and self._counter_advances(a, b)

    def _advance(self, obs: Obs[T], out: list[Placed[T]]) -> None:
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

    # ---- segments ----

    def _open(self, hold: OpeningHold[T], out: list[Placed[T]]) -> None:
        """The hold ends: the backlog is returned, the line fitted to the rest, which are then
        judged in order as if they had come now."""
        self._hold = None
        floor = hold.recent_floor()
        backlog, live = hold.split_backlog(floor)
        queued = "queued before the stream was read"
        out.extend(Placed(obs.item, BACKLOG, None, obs.h_ns, queued) for obs in backlog)
        self.envelope.start(hold.held[-1].t_ns * 1e-9, floor, hold.prefit_minima(live, floor))
        for obs in live:
            if self._below or self._hold is not None:
                self._take(obs, out)
                continue
            problem = self._judge(obs)
            if problem is None:
                self._refute(out)
                self._advance(obs, out)
            elif problem.startswith(BELOW):
                self._below = [obs]
            elif problem.startswith(LATE):
                obs.reason = problem
                self._jumped.append(obs)
            else:
                out.append(self._quarantine(obs, problem))

    def _begin_segment(self, out: list[Placed[T]]) -> None:
        """A real jump: the run that showed it opens the new segment like a stream opens (held
        until settled and fitted)."""
        run, self._jumped = self._jumped, []
        if self._pending is not None:
            self._accept(self._pending, out)
        self.segments += 1
        self._new_segment(run)
        if self._latency_seen() and self._hold is not None and self._hold.ready():
            self._open(self._hold, out)

    # ---- the verdicts ----

    def _accept(self, obs: Obs[T], out: list[Placed[T]]) -> None:
        self._last = obs
        t_s = obs.t_ns * 1e-9
        # A sample read in a run of early reads with one sampled more than step_s before it waited
        # in a backlog (a stalled reader): its delay is the reader's, which can tilt the line up
        # towards it (each read of the backlog's first sample made a window minimum seconds high)
        if (obs.t_ns - obs.burst_t_ns) * 1e-9 <= self.step_s:
            self.envelope.add(obs.d_s, t_s)
        bound_s = self.envelope.bound_s(t_s)
        self.bounds.add(bound_s)
        out.append(Placed(obs.item, OK, self.to_host_ns(obs.t_ns), obs.h_ns, "", self.segments, bound_s))

    def _quarantine(self, obs: Obs[T], reason: str) -> Placed[T]:
        return Placed(obs.item, QUARANTINED, None, obs.h_ns, reason, self.segments)

    def quality(self) -> TimelineQuality:
        env = self.envelope
        rtt = min((r[2] for r in env.round_trips()), default=None)
        last_s = self._last.t_ns * 1e-9 if self._last is not None else env.known_s
        return TimelineQuality(
            offset_s=(env.a - env.latency_s()) if env.ready else float("nan"),
            drift_ppm=(1.0 / (1.0 + env.b) - 1.0) * 1e6,
            uncertainty_s=self.bounds.quantile_s(0.99),
            uncertainty_max_s=self.bounds.max_s if self.bounds.n else float("inf"),
            uncertainty_now_s=env.bound_s(last_s),
            windows=len(env.minima),
            segments=self.segments,
            round_trips=len(env.round_trips()),
            round_trips_measured=self.round_trips_measured,
            round_trips_rejected=self.round_trips_rejected,
            round_trip_limit_s=env.round_trip_limit_s,
            min_round_trip_s=rtt,
        )
