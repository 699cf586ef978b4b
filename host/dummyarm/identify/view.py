"""identify.rrd and the live view: the grasp path, the estimated arm, l_h1 and l_h2 with their
intervals, the grasp force against its limit, the phase and the stop (layout and entity paths:
`identify.blueprint`).

Rows are gathered and sent in columns (`send_columns`) every FLUSH_S of wall time. The file gets
every row. The live view has a stream of its own (same recording id) and gets four messages a
flush: the force, l_h1, l_h2 (every row: a spike stays a spike) and one row holding the grasp
path so far with the current arm, since rerun's web viewer ingests incoming messages for about
10 ms of each frame it draws (rerun-io/rerun#7678) and a software-rendered page draws one or two
frames a second: what it keeps up with is a count of messages, not of rows
(tests/bench/live_view_bench.py).
After the stop the estimate no longer changes, but the arm moves: from then on the estimated arm is
the final estimate localised on the measured grasp (eq. 29: the elbow l_h2 behind the grasp along
the forearm, the shoulder where it was estimated), so it comes down with the dummy.
session.rrd of the same session shares this recording's id, application id, blueprint, `time`
timeline and live viewer (`shared()`), so the dummy's true arm is drawn beside the estimate and
the two files scrub together.
"""

from __future__ import annotations

import dataclasses
import math
import os
import time
import uuid

import numpy as np
import rerun as rr
from dummyarm import clock
from dummyarm.arm.frame import SagittalFrame
from dummyarm.arm.pose import elbow_from_grasp
from dummyarm.capture.live import LiveViewer
from dummyarm.capture.view import SharedRecording, open_recording
from dummyarm.identify import blueprint as bp
from dummyarm.identify.online import Snapshot
from dummyarm.identify.status import interval_mm

# Sent once FLUSH_ROWS samples (1 s at 100 Hz) are in and FLUSH_S of wall time has passed, or
# after FLUSH_MAX_S whatever came: a slow run (the lock-step twin on a loaded machine) does not
# fill the file with tiny chunks. A software-rendered page draws about one frame a second on a
# loaded machine, and with flushes every 0.25 s it fell twice as far behind as with 1 s.
FLUSH_S, FLUSH_ROWS, FLUSH_MAX_S = 1.0, 100, 2.0
NAN3 = [math.nan] * 3  # an undetermined length: a gap in its series, not a number
# the live path keeps a point once it is this far from the last kept one: the same line at the
# view's scale (1.5 mm radius), a few hundred points for a lift instead of 100 a second
LIVE_PATH_STEP_MM = 1.0


def _in_s(xz: np.ndarray) -> np.ndarray:
    """(N, 2) points of S's x-z plane as 3D points (y = 0)."""
    return np.column_stack([xz[:, 0], np.zeros(len(xz)), xz[:, 1]])


def _thinned(kept: np.ndarray, new: np.ndarray) -> np.ndarray:
    """`kept` and those of the points `new` that lie LIVE_PATH_STEP_MM or more from the last kept."""
    out = list(kept)
    for p in new:
        if not out or np.linalg.norm(p - out[-1]) >= LIVE_PATH_STEP_MM:
            out.append(p)
    return np.asarray(out).reshape(-1, 3)


def _localised(snap: Snapshot, x_mm: float, z_mm: float, psi_rad: float) -> Snapshot:
    """`snap`'s arm moved to the grasp (x_mm, z_mm, psi_rad) by eq. 29."""
    grasp = np.array([[x_mm, z_mm]])
    elbow = elbow_from_grasp(grasp, np.array([psi_rad]), snap.l2_mm)[0]
    return dataclasses.replace(snap, elbow_xz_mm=tuple(elbow), grasp_xz_mm=(x_mm, z_mm))


class IdentifyView:
    """identify.rrd (`path`, or none) and the live view (`live`); fed by identify's loop."""

    def __init__(
        self, path: str | os.PathLike[str] | None, live: LiveViewer | str | None, max_force_n: float
    ) -> None:
        self.recording_id = uuid.uuid4().hex
        self.t0_host_ns = clock.now_ns()
        self.blueprint = bp.blueprint(max_force_n)
        self.live = LiveViewer(live) if isinstance(live, str) else live
        self.max_force_n = max_force_n
        # the file (every row) and the live view (four messages a flush), each if asked for
        self.rec = None if path is None else open_recording(path, None, self.blueprint, self.recording_id)
        self.live_rec = None
        if self.live is not None:
            self.live_rec = open_recording(None, self.live, self.blueprint, self.recording_id)
        self._static()
        self._rows: dict[str, list] = {k: [] for k in ("time", "lift", "xz", "force")}
        self._arm: dict[str, list] = {k: [] for k in ("time", "lift", "strip", "lengths")}
        self._events: dict[str, list] = {k: [] for k in ("time", "lift", "text", "level")}
        self._path_last: np.ndarray | None = None
        self._live_path = np.empty((0, 3))  # the path so far, thinned (LIVE_PATH_STEP_MM)
        self._live_arm: np.ndarray | None = None  # the last estimated arm, as a strip
        self._snap: Snapshot | None = None
        self._last_snap: Snapshot | None = None  # the estimate the arm is localised with after the stop
        self._phase: str | None = None
        self._stopped = False
        self._l1_determined = False
        self._sent_at = time.monotonic()

    def _streams(self) -> list[rr.RecordingStream]:
        return [r for r in (self.rec, self.live_rec) if r is not None]

    def _static(self) -> None:
        for rec in self._streams():
            rec.log("s", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
            for (name, entity), (line, band) in zip(
                bp.LENGTHS.items(), ((bp.L1_COLOR, bp.L1_BAND), (bp.L2_COLOR, bp.L2_BAND)), strict=True
            ):
                names = [name + suffix for suffix in bp.LENGTH_SERIES]
                series = rr.SeriesLines(colors=[line, band, band], names=names, widths=[2.5, 1.0, 1.0])
                rec.log(entity, series, static=True)
            names, colors = ["grasp force", "limit"], [bp.FORCE_COLOR, bp.LIMIT_COLOR]
            rec.log(bp.FORCE, rr.SeriesLines(colors=colors, names=names, widths=[2.0, 2.0]), static=True)
        if self.rec is not None:
            self.rec.log(
                bp.PATH, rr.LineStrips3D.from_fields(colors=[bp.PATH_COLOR], radii=[1.5]), static=True
            )
            self.rec.log(bp.ARM, rr.LineStrips3D.from_fields(colors=[bp.ARM_COLOR], radii=[5.0]), static=True)
        if self.live_rec is not None:
            strips = rr.LineStrips3D.from_fields(colors=[bp.PATH_COLOR, bp.ARM_COLOR], radii=[1.5, 5.0])
            self.live_rec.log(bp.LIVE_ARM, strips, static=True)

    def shared(self) -> SharedRecording:
        """For session.rrd: one recording with this one."""
        shown = bp.SESSION_SHOWN
        return SharedRecording(self.recording_id, self.t0_host_ns, self.blueprint, self.live, shown)

    def estimate(self, snap: Snapshot, frame: SagittalFrame, target_mm: float) -> None:
        """The online estimate after a sample; logged with that sample (`sample`)."""
        self._snap = self._last_snap = snap

    def _event(self, t: float, t_lift: float, text: str, level: str = "INFO") -> None:
        for key, value in zip(self._events, (t, t_lift, text, level), strict=True):
            self._events[key].append(value)

    def sample(
        self,
        t_s: float,
        t_host_ns: int,
        x_mm: float,
        z_mm: float,
        force_n: float,
        phase: str,
        stopped: object,
        psi_rad: float | None = None,
    ) -> None:
        """One robot sample of the lift: `t_s` on the lift clock, `stopped` the commander's StopRecord,
        `psi_rad` the forearm's orientation in S (to localise the estimated arm after the stop)."""
        t = (t_host_ns - self.t0_host_ns) * 1e-9
        for key, value in zip(self._rows, (t, t_s, (x_mm, z_mm), force_n), strict=True):
            self._rows[key].append(value)
        if phase != self._phase:
            self._phase = phase
            self._event(t, t_s, f"phase: {phase}")
        if stopped is not None and not self._stopped:
            self._stopped = True
            self._event(t, t_s, f"stop: {stopped.reason} ({stopped.detail})", "WARN")
        snap, self._snap = self._snap, None
        if snap is None and stopped is not None and psi_rad is not None and self._last_snap is not None:
            snap = _localised(self._last_snap, x_mm, z_mm, psi_rad)
        if snap is not None:
            self._estimate_row(t, t_s, snap)
        waited = time.monotonic() - self._sent_at
        if waited >= FLUSH_MAX_S or (waited >= FLUSH_S and len(self._rows["time"]) >= FLUSH_ROWS):
            self.flush()

    def _estimate_row(self, t: float, t_s: float, snap: Snapshot) -> None:
        a = self._arm
        a["time"].append(t)
        a["lift"].append(t_s)
        arm = np.array([snap.shoulder_xz_mm, snap.elbow_xz_mm, snap.grasp_xz_mm])
        # an arm whose shoulder is not known (l_h1 undetermined) is drawn from the elbow
        known = interval_mm("l_h1", snap.l1_mm, snap.l1_halfwidth_mm) is not None
        a["strip"].append(_in_s(arm if known else arm[1:]))
        lengths = []
        for name, value, half in (
            ("l_h1", snap.l1_mm, snap.l1_halfwidth_mm),
            ("l_h2", snap.l2_mm, snap.l2_halfwidth_mm),
        ):
            interval = interval_mm(name, value, half)
            lengths += NAN3 if interval is None else [value, *interval]
        a["lengths"].append(lengths)
        if snap.flagged_determined and not self._l1_determined:
            self._event(t, t_s, f"l_h1 determined: {snap.l1_mm:.1f} mm +- {snap.l1_halfwidth_mm:.1f} (95 %)")
        self._l1_determined = snap.flagged_determined

    _timelines = ((bp.SESSION_TIMELINE, "time"), (bp.LIFT_TIMELINE, "lift"))

    def _times(self, rows: dict[str, list]) -> list[rr.TimeColumn]:
        return [rr.TimeColumn(name, duration=np.asarray(rows[key])) for name, key in self._timelines]

    def flush(self) -> None:
        self._sent_at = time.monotonic()
        rows, arm, events = self._rows, self._arm, self._events
        streams = self._streams()
        if rows["time"]:
            times = self._times(rows)
            force = np.column_stack([rows["force"], np.full(len(rows["force"]), self.max_force_n)])
            for rec in streams:
                rec.send_columns(bp.FORCE, times, rr.Scalars.columns(scalars=force))
        if arm["time"]:
            times = self._times(arm)
            lengths = np.asarray(arm["lengths"])
            for rec in streams:
                for i, entity in enumerate(bp.LENGTHS.values()):
                    rec.send_columns(entity, times, rr.Scalars.columns(scalars=lengths[:, 3 * i : 3 * i + 3]))
            if self.rec is not None:
                self.rec.send_columns(bp.ARM, times, rr.LineStrips3D.columns(strips=arm["strip"]))
            self._live_arm = arm["strip"][-1]
        if rows["time"]:
            xz = _in_s(np.asarray(rows["xz"]))
            last = [rr.TimeColumn(name, duration=rows[key][-1:]) for name, key in self._timelines]
            if self.rec is not None:
                stretch = xz if self._path_last is None else np.vstack([self._path_last, xz])
                self.rec.send_columns(bp.PATH, last, rr.LineStrips3D.columns(strips=[stretch]))
            self._path_last = xz[-1:]
            if self.live_rec is not None:
                self._live_path = _thinned(self._live_path, xz)
                strips = [self._live_path] + ([] if self._live_arm is None else [self._live_arm])
                row = rr.LineStrips3D.columns(strips=strips).partition([len(strips)])  # one row
                self.live_rec.send_columns(bp.LIVE_ARM, last, row)
        if events["time"]:
            text = rr.TextLog.columns(text=events["text"], level=events["level"])
            for rec in streams:
                rec.send_columns(bp.EVENTS, self._times(events), text)
        for d in (rows, arm, events):
            for v in d.values():
                v.clear()

    def close(self) -> None:
        """Flush and disconnect both; the live one stays for the viewer's `hold` when it keeps it."""
        self.flush()
        for rec in self._streams():
            rec.flush()
            if rec is self.live_rec and self.live is not None and self.live.keep(rec):
                continue
            rec.disconnect()
