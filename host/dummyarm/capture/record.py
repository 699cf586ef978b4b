"""The capture engine: already-opened streams in, a session directory out.

One receiver thread per stream only receives and queues; the calling thread is the one writer
(MCAP, rerun, meta.json), so a slow disk never stalls a receiver, and a receiver's trouble (a
port that vanished, a robot gone quiet) is reported without stopping the others. The twin calls
`record()` with its emulated devices; `dummyarm capture` with the bench's.
"""

from __future__ import annotations

import collections
import contextlib
import dataclasses
import queue
import threading
import time
import traceback
import uuid
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from dummyarm import __version__
from dummyarm import params as hw
from dummyarm.capture import applied_calibration as capture_calibration
from dummyarm.capture import meta as metafile
from dummyarm.capture import msgs
from dummyarm.capture.decoders import describe_robot
from dummyarm.capture.mcapfile import McapSessionWriter
from dummyarm.capture.view import SessionView
from dummyarm.dummy.calibration import Calibration
from dummyarm.dummy.link import DummyLink, DummySample
from dummyarm.errors import DummyarmError
from dummyarm.robot.stream import RobotSample, RobotStream
from dummyarm.timeline import clock
from dummyarm.timeline.sagittal import (
    DEFAULT_FOREARM_AXIS,
    SagittalFrame,
    frame_at_grasp,
    grasp_path,
    orientations_in_plane,
)
from dummyarm.timeline.streams import RawRecord, Stream
from dummyarm.timeline.sync import ClockSync, MonotonicStamps

MCAP_NAME = "session.mcap"
META_NAME = "meta.json"
RRD_NAME = "session.rrd"
TRUTH_NAME = "truth.json"
BATCH_WAIT_S = 0.01  # the writer's pause when the queue is empty
BATCH_MAX = 5000  # units handled before the writer looks at its clocks again
END_DRAIN_S = 0.5  # wall time the receivers run on after the stop, for units already on their way


@dataclass
class Status:
    """What the live status line shows; also handed to `CaptureConfig.on_status`."""

    elapsed_s: float
    dummy_hz: float
    robot_hz: float
    lost_samples: int
    crc_errors: int  # serial frames whose CRC failed (also in `rejected`)
    rejected: dict[str, int]  # frames the decoders refused (CRC, COBS, identifier...), by source
    sync_offset_s: float | None  # host - dummy clock
    sync_uncertainty_ms: float | None  # of a mapped dummy time; inf until the fit has windows
    silent: list[str]  # streams that stopped delivering
    queued: int  # items waiting for the writer

    def line(self) -> str:
        rejected = sum(self.rejected.values())
        sync = (
            "sync -"
            if self.sync_offset_s is None
            else f"sync ±{self.sync_uncertainty_ms:.2f} ms (offset {self.sync_offset_s:+.4f} s)"
        )
        silent = f"  SILENT: {', '.join(self.silent)}" if self.silent else ""
        return (
            f"{self.elapsed_s:7.1f} s  dummy {self.dummy_hz:6.1f} Hz  robot {self.robot_hz:7.1f} Hz  "
            f"lost {self.lost_samples}  crc {self.crc_errors}  bad frames {rejected}  {sync}{silent}"
        )


@dataclass
class CaptureConfig:
    """How to capture. Everything has a bench default; the twin fills in what it knows."""

    params: hw.HardwareParams = field(default_factory=hw.load)
    calibration: Calibration | None = None  # None: the device's file, its EEPROM table, or nominal
    calibration_file: str | None = None  # a calibration file to use instead
    robot_config: dict[str, Any] = field(default_factory=dict)  # e.g. {"link": "fri", "tcp_m": [...]}
    forearm_axis: tuple[float, float, float] = DEFAULT_FOREARM_AXIS
    grasp_time_ns: int | None = None  # host time that sets S; None: the first robot pose
    view: str | None = None  # None, "spawn" or "serve"
    write_rrd: bool = True
    flush_period_s: float = 0.5  # wall clock; crash safety needs <= 1 s
    meta_period_s: float = 1.0
    status_period_s: float = 0.5
    silence_s: float = 1.0  # a stream with nothing for this long is reported silent
    # PING round trips give the sync the one-way latency that receive times alone cannot
    # (dummyarm.timeline.sync); None: no pings (a link without ping(), or a twin that wants none).
    ping_period_s: float | None = 1.0
    on_status: Callable[[Status], None] | None = None
    extra_meta: dict[str, Any] = field(default_factory=dict)


@dataclass
class CaptureResult:
    out_dir: Path
    meta: dict[str, Any]
    ended_cleanly: bool
    problems: list[str]


def prepare_out_dir(out_dir: str | Path, force: bool = False, create: bool = True) -> Path:
    """Create the session directory; refuse a non-empty one unless `force` (create=False: check only)."""
    p = Path(out_dir)
    if p.exists() and not p.is_dir():
        raise DummyarmError(f"{p} exists and is not a directory")
    if p.is_dir() and any(p.iterdir()) and not force:
        raise DummyarmError(f"{p} is not empty; choose a new directory or pass --force to overwrite")
    if not create:
        return p
    try:
        p.mkdir(parents=True, exist_ok=True)
        for name in (MCAP_NAME, META_NAME, RRD_NAME, TRUTH_NAME):
            (p / name).unlink(missing_ok=True)
    except OSError as e:
        raise DummyarmError(f"cannot create session directory {p}: {e.strerror}") from None
    return p


def _receiver(stream: Stream, kind: str, out: queue.SimpleQueue, stop: threading.Event) -> None:
    reported: str | None = None
    while not stop.is_set():
        try:
            record = stream.recv(timeout=0.1)
        except Exception as e:  # a receiver must outlive any one fault of its stream
            message = str(e) if isinstance(e, (DummyarmError, OSError)) else traceback.format_exc(limit=3)
            if message != reported:
                out.put(("event", kind, message))
                reported = message
            stop.wait(0.5)
            continue
        if record is not None:
            reported = None
            out.put((kind, record))


def _pinger(dummy: DummyLink, period_s: float, out: queue.SimpleQueue, stop: threading.Event) -> None:
    while not stop.wait(period_s):
        try:
            dummy.ping()
        except DummyarmError:
            out.put(("count", "ping_failures"))
        else:
            out.put(("count", "pongs"))


def _describe(stream: Stream) -> dict[str, Any]:
    return {
        "source": type(stream).__name__,
        "info": stream.info,
        "stats": dict(stream.stats),
    }


class _Session:
    """The writer's state: files, counters, the sagittal frame once set."""

    def __init__(
        self, out_dir: Path, dummy: DummyLink, robot: RobotStream | None, config: CaptureConfig
    ) -> None:
        self.out_dir, self.dummy, self.robot, self.config = out_dir, dummy, robot, config
        self.calibration = config.calibration or capture_calibration.for_link(
            dummy, config.params, config.calibration_file
        )
        self.joint_names = [j.name for j in config.params.joints]
        self.session_id = uuid.uuid4().hex
        self.host_to_unix_ns = time.time_ns() - clock.now_ns()
        self.started_host_ns = clock.now_ns()
        self.started_unix = time.time()
        self.end_host_ns: int | None = None
        self.mcap = McapSessionWriter(out_dir / MCAP_NAME, self.host_to_unix_ns)
        self.view: SessionView | None = None
        if config.write_rrd or config.view:
            rrd = out_dir / RRD_NAME if config.write_rrd else None
            try:
                self.view = SessionView(rrd, config.params, self.session_id, config.view)
            except Exception as e:  # rerun's own errors (no viewer to spawn, a port in use)
                self.mcap.abandon()
                raise DummyarmError(f"cannot start the rerun recording or viewer ({config.view}): {e}") from e
        if self.view is not None:
            self.view.start_at(self.started_host_ns)
        self.dummy_sync: ClockSync | None = dummy.sync
        # FRI's controller clock is mapped here; a CAN robot stamps with host time already.
        self.robot_sync = ClockSync()
        self.dummy_stamps, self.robot_stamps = MonotonicStamps(), MonotonicStamps()
        self.frame: SagittalFrame | None = None
        self.counts: Counter[str] = Counter()
        self.window: Counter[str] = Counter()
        self.last_seen_ns: dict[str, int] = {}
        self.silent: set[str] = set()
        self.events: collections.deque[str] = collections.deque(maxlen=200)  # counts keep the totals
        self._grasp_pending: list[tuple[int, int, np.ndarray, np.ndarray]] = []
        self.first_ns: dict[str, int] = {}
        self.last_ns: dict[str, int] = {}

    # ---- items from the receivers ----

    def _in_session(self, t_host_ns: int) -> bool:
        """Units outside [start, end] are dropped together with their decoded samples, so every
        recorded sample has its raw bytes beside it (a unit received before the taps were
        installed, or after the capture was told to stop)."""
        if t_host_ns < self.started_host_ns:
            self.counts["before_session"] += 1
            return False
        if self.end_host_ns is not None and t_host_ns > self.end_host_ns:
            self.counts["after_session"] += 1
            return False
        return True

    def raw(self, r: RawRecord) -> None:
        if not self._in_session(r.t_host_ns):
            return
        self.mcap.raw(r.source, r.data, r.t_host_ns)
        self.counts[f"raw_{r.source}"] += 1
        if not r.ok:
            self.counts[f"rejected_{r.source}"] += 1

    def _seen(self, kind: str, t_host_ns: int) -> None:
        self.first_ns.setdefault(kind, t_host_ns)
        self.last_ns[kind] = t_host_ns
        self.last_seen_ns[kind] = clock.now_ns()
        if kind in self.silent:
            self.silent.discard(kind)
            self.event(kind, "delivering again")
        self.window[kind] += 1
        self.counts[f"{kind}_samples"] += 1

    def dummy_sample(self, s: DummySample) -> None:
        if not self._in_session(s.t_host_ns):
            return
        self._seen("dummy", s.t_host_ns)
        t_ns = s.t_host_ns
        sync = self.dummy_sync
        if sync is not None and sync.ready:
            t_ns = round(sync.to_host(s.t_device_us * 1e-6) * 1e9)
        t_ns = self.dummy_stamps(t_ns, s.t_device_us * 1000)
        counts10 = np.asarray(s.adc, float) / (1 << (s.adc_bits - 10))
        angles = self.calibration.angles_rad(counts10)  # the same arithmetic replay repeats
        self.mcap.write(
            msgs.JOINTS_TOPIC,
            msgs.JOINT_STATE[0],
            msgs.joint_state(t_ns + self.host_to_unix_ns, self.joint_names, angles.tolist()),
            s.t_host_ns,
        )
        if self.view is not None:
            self.view.dummy(t_ns, angles, counts10)

    def robot_sample(self, s: RobotSample) -> None:
        if not self._in_session(s.t_host_ns):
            return
        self._seen("robot", s.t_host_ns)
        self.robot_sync.observe(s.t_robot_ns * 1e-9, s.t_host_ns * 1e-9)
        t_ns = self.robot_stamps(round(self.robot_sync.to_host(s.t_robot_ns * 1e-9) * 1e9), s.t_robot_ns)
        self.mcap.write(
            msgs.TCP_TOPIC,
            msgs.POSE_STAMPED[0],
            msgs.pose_stamped(t_ns + self.host_to_unix_ns, msgs.BASE_FRAME, s.position_m, s.quaternion_wxyz),
            s.t_host_ns,
        )
        if self.view is not None:
            self.view.robot(t_ns, s.position_m)
        if self.frame is None and (self.config.grasp_time_ns is None or t_ns >= self.config.grasp_time_ns):
            self._set_frame(s, t_ns)
        if self.frame is not None:
            self._grasp_pending.append((t_ns, s.t_host_ns, s.position_m, s.quaternion_wxyz))

    def flush_grasp(self) -> None:
        """Grasp poses in S for the robot poses since the last flush, computed in one batch."""
        pending, self._grasp_pending = self._grasp_pending, []
        if not pending or self.frame is None:
            return
        t_ns = [p[0] for p in pending]
        position = np.array([p[2] for p in pending])
        quat = np.array([p[3] for p in pending])
        x_mm, z_mm, psi_rad = grasp_path(self.frame, position, quat)
        q_s = orientations_in_plane(self.frame, quat)
        for i, (t, t_host, _, _) in enumerate(pending):
            self.mcap.write(
                msgs.GRASP_TOPIC,
                msgs.POSE_STAMPED[0],
                msgs.pose_stamped(
                    t + self.host_to_unix_ns,
                    msgs.SAGITTAL_FRAME,
                    [x_mm[i] * 1e-3, 0.0, z_mm[i] * 1e-3],
                    q_s[i],
                ),
                t_host,
            )
        if self.view is not None:
            self.view.grasp(t_ns, x_mm, z_mm, psi_rad)

    def _set_frame(self, s: RobotSample, t_ns: int) -> None:
        try:
            self.frame = frame_at_grasp(s.position_m, s.quaternion_wxyz, self.config.forearm_axis)
        except DummyarmError as e:
            self.event("robot", f"no sagittal frame at this pose yet: {e}")
            return
        self.grasp_time_ns = t_ns
        q = _rotation_to_quat(self.frame.rotation.T)  # S's axes in the base frame
        self.mcap.write(
            msgs.TF_STATIC_TOPIC,
            msgs.TF_MESSAGE[0],
            msgs.tf_static(
                t_ns + self.host_to_unix_ns, msgs.BASE_FRAME, msgs.SAGITTAL_FRAME, self.frame.origin_m, q
            ),
            s.t_host_ns,
        )
        if self.view is not None:
            self.view.sagittal(self.frame)

    def event(self, kind: str, message: str) -> None:
        t = (clock.now_ns() - self.started_host_ns) * 1e-9
        self.events.append(f"{t:.3f} s {kind}: {message}")
        self.counts[f"events_{kind}"] += 1

    # ---- periodic work ----

    def check_silence(self) -> None:
        now = clock.now_ns()
        limit = self.config.silence_s * 1e9
        streams = ["dummy"] + (["robot"] if self.robot is not None else [])
        for kind in streams:
            last = self.last_seen_ns.get(kind, self.started_host_ns)
            if kind not in self.silent and now - last > limit:
                self.silent.add(kind)
                self.counts[f"silences_{kind}"] += 1
                self.event(kind, f"nothing received for {self.config.silence_s:g} s")

    def status(self, dt_s: float) -> Status:
        sync_offset = sync_unc = None
        if self.dummy_sync is not None and self.dummy_sync.ready:
            q = self.dummy_sync.quality()
            sync_offset, sync_unc = q.offset_s, q.uncertainty_s * 1e3
        s = Status(
            elapsed_s=(clock.now_ns() - self.started_host_ns) * 1e-9,
            dummy_hz=self.window["dummy"] / dt_s if dt_s > 0 else 0.0,
            robot_hz=self.window["robot"] / dt_s if dt_s > 0 else 0.0,
            lost_samples=int(self.dummy.stats.get("lost_samples", 0)),
            crc_errors=int(self.dummy.stats.get("BAD_CRC", 0)),
            rejected={
                k.removeprefix("rejected_"): v for k, v in self.counts.items() if k.startswith("rejected_")
            },
            sync_offset_s=sync_offset,
            sync_uncertainty_ms=sync_unc,
            silent=sorted(self.silent),
            queued=0,
        )
        self.window.clear()
        return s

    def meta(self, ended_cleanly: bool, problems: list[str]) -> dict[str, Any]:
        def sync_doc(sync: ClockSync | None) -> dict[str, Any] | None:
            return None if sync is None or not sync.ready else dataclasses.asdict(sync.quality())

        now = clock.now_ns()
        doc: dict[str, Any] = {
            "format": metafile.FORMAT,
            "session_id": self.session_id,
            "software": {"dummyarm": __version__},
            "started_unix_s": self.started_unix,
            "started_host_ns": self.started_host_ns,
            "ended_host_ns": now,
            "duration_s": (now - self.started_host_ns) * 1e-9,
            "host_to_unix_ns": self.host_to_unix_ns,
            "ended_cleanly": ended_cleanly,
            "problems": problems,
            "events": list(self.events),
            "dummy": {
                **_describe(self.dummy),
                "joint_names": self.joint_names,
                "calibration": capture_calibration.to_json(self.calibration),
                "sync": sync_doc(self.dummy_sync),
            },
            "robot": None
            if self.robot is None
            else {
                **_describe(self.robot),
                "decoder": describe_robot(self.robot),
                "config": self.config.robot_config,
                "sync": sync_doc(self.robot_sync),
            },
            "sagittal": None
            if self.frame is None
            else {**self.frame.to_json(), "grasp_time_host_ns": self.grasp_time_ns},
            "forearm_axis": list(self.config.forearm_axis),
            "counts": dict(self.counts),
            "first_host_ns": self.first_ns,
            "last_host_ns": self.last_ns,
            "params_file": str(self.config.params.source),
            "files": {"mcap": MCAP_NAME, "rrd": RRD_NAME if self.config.write_rrd else None},
            **self.config.extra_meta,
        }
        return doc

    def write_meta(self, ended_cleanly: bool, problems: list[str]) -> None:
        metafile.write(self.out_dir / META_NAME, self.meta(ended_cleanly, problems))


def _rotation_to_quat(matrix: np.ndarray) -> np.ndarray:
    return Rotation.from_matrix(matrix).as_quat(scalar_first=True)


def record(
    dummy: DummyLink,
    robot: RobotStream | None,
    out_dir: str | Path,
    config: CaptureConfig | None = None,
    stop: threading.Event | None = None,
    duration_s: float | None = None,
) -> CaptureResult:
    """Capture `dummy` (and `robot`) into `out_dir` until `stop` is set or `duration_s` passes.

    The streams stay open (the caller owns them). A failed write (a full disk, a file size limit)
    ends the capture at once: everything flushed before it stays readable, meta.json says what
    happened, and DummyarmError is raised after finalising. `duration_s` is host-clock time, so
    a twin running faster than real time gets that much session time.
    """
    config = config or CaptureConfig()
    stop = stop or threading.Event()
    out = Path(out_dir)
    if not out.is_dir():
        out = prepare_out_dir(out)
    items: queue.SimpleQueue = queue.SimpleQueue()
    receivers_stop = threading.Event()
    # Taps first, then the session's start time: a unit received before that start is dropped
    # with its decoded sample, so every recorded sample has its raw bytes beside it.
    dummy.raw_tap = lambda r: items.put(("raw", r))
    streams: list[tuple[Stream, str]] = [(dummy, "dummy")]
    if robot is not None:
        robot.raw_tap = lambda r: items.put(("raw", r))
        streams.append((robot, "robot"))
    try:
        session = _Session(out, dummy, robot, config)
    except (OSError, DummyarmError) as e:
        dummy.raw_tap = None
        if robot is not None:
            robot.raw_tap = None
        if isinstance(e, DummyarmError):
            raise
        raise DummyarmError(f"cannot write to {out}: {e.strerror}") from None
    threads = [
        threading.Thread(
            target=_receiver, args=(s, k, items, receivers_stop), name=f"capture-{k}", daemon=True
        )
        for s, k in streams
    ]
    pinger_stop = threading.Event()
    pinger: threading.Thread | None = None
    if config.ping_period_s and dummy.supports_ping:
        pinger = threading.Thread(
            target=_pinger,
            args=(dummy, config.ping_period_s, items, pinger_stop),
            name="capture-ping",
            daemon=True,
        )
        threads.insert(0, pinger)  # stopped first: every PONG it counted is then in the queue
    for t in threads:
        t.start()
    handlers = {"raw": session.raw, "dummy": session.dummy_sample, "robot": session.robot_sample}
    problems: list[str] = []
    write_error: str | None = None
    end_ns = None if duration_s is None else session.started_host_ns + int(duration_s * 1e9)
    wall = time.monotonic()
    next_flush = wall + config.flush_period_s
    next_meta = wall + config.meta_period_s
    last_status = wall
    next_status = wall + config.status_period_s

    def handle(item: tuple) -> None:
        if item[0] == "event":
            session.event(item[1], item[2])
        elif item[0] == "count":
            session.counts[item[1]] += 1
        else:
            handlers[item[0]](item[1])

    try:
        session.write_meta(False, problems)
        while not stop.is_set() and (end_ns is None or clock.now_ns() < end_ns):
            handled = 0
            try:
                while handled < BATCH_MAX:  # drain what is there, then look at the clocks
                    handle(items.get_nowait())
                    handled += 1
            except queue.Empty:
                # Let units accumulate: one wake-up per batch instead of one per unit (2 kHz
                # and more with FRI), which costs more CPU than writing them.
                stop.wait(BATCH_WAIT_S)
            wall = time.monotonic()
            if wall >= next_flush:
                session.flush_grasp()
                session.mcap.flush()
                if session.view is not None:
                    session.view.flush()
                session.check_silence()
                next_flush = wall + config.flush_period_s
            if wall >= next_meta:
                session.write_meta(False, problems)
                next_meta = wall + config.meta_period_s
            if wall >= next_status and config.on_status is not None:
                status = session.status(wall - last_status)
                status.queued = items.qsize()
                config.on_status(status)
                last_status, next_status = wall, wall + config.status_period_s
        # The end: units received up to `end_host_ns` are in the session, later ones are not.
        # Receivers and taps run on for a moment, so a sample still in a link's queue when the
        # stop came is recorded with the raw unit already tapped for it.
        pinger_stop.set()
        if pinger is not None:
            pinger.join(timeout=3.0)  # its last PONG comes before the end
        session.end_host_ns = clock.now_ns()
        drain_until = time.monotonic() + END_DRAIN_S
        while time.monotonic() < drain_until:
            with contextlib.suppress(queue.Empty):
                handle(items.get(timeout=0.02))
    except OSError as e:
        write_error = f"writing the session failed ({e.strerror or e}); capture stopped"
        problems.append(write_error)
    finally:
        pinger_stop.set()
        receivers_stop.set()
        for t in threads:
            t.join(timeout=3.0)
        dummy.raw_tap = None
        if robot is not None:
            robot.raw_tap = None
    ended_cleanly = write_error is None
    if ended_cleanly:
        try:
            while True:  # what the receivers queued before they stopped
                handle(items.get_nowait())
        except queue.Empty:
            pass
        except OSError as e:
            write_error = f"writing the session failed ({e.strerror or e}); capture stopped"
            problems.append(write_error)
            ended_cleanly = False
    if ended_cleanly:
        try:
            session.flush_grasp()
            session.mcap.close(
                {"session_id": session.session_id, "host_to_unix_ns": str(session.host_to_unix_ns)}
            )
        except OSError as e:
            write_error = f"finishing session.mcap failed ({e.strerror or e})"
            problems.append(write_error)
            ended_cleanly = False
    if not ended_cleanly:
        session.mcap.abandon()
    if session.view is not None:
        with contextlib.suppress(Exception):  # the rrd is a view; the MCAP is the record
            session.view.close()
    doc = session.meta(ended_cleanly, problems)
    try:
        metafile.write(out / META_NAME, doc)
    except OSError as e:
        problems.append(f"meta.json could not be written ({e.strerror}); the last periodic one stays")
    if write_error is not None:
        raise DummyarmError(
            f"{write_error}. Everything flushed before the failure is kept in {out / MCAP_NAME} "
            f"({doc['duration_s']:.1f} s recorded); free some space and start a new session."
        )
    return CaptureResult(out, doc, ended_cleanly, problems)
