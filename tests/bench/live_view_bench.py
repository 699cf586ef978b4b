"""How far behind the live view is at the end of an identify at 100 Hz, in headless Chromium
with software GL (the web viewer `--view serve` prints).

A grasp path of S seconds at 100 Hz (`estimate.synthetic`, the paper's shape) goes through the
online estimator first (not timed); its samples and estimates are then logged in real time, 100 a
second, as identify logs them, to a served web viewer that Chromium has open. At the end a marker
(a magenta box in the arm's view) is logged, after the view's closing flush, as identify closes
its view when the lift ends; the lag is the time from then until a screenshot of Chromium's shows
it: the viewer has ingested every message before it and drawn a frame. It counts the wait for the
page's next frame, the frames it spends ingesting what is queued (rerun's web viewer ingests for
about 10 ms of each frame it draws: rerun-io/rerun#7678), the frame with the marker and the
screenshot (which waits for a frame of its own; its time on the still page is printed). During
the run the view is also up to identify.view.FLUSH_S behind by its flush period; at the end it is
not, since the closing flush sends all. The run starts once the page has drawn a first marker,
so the page's own start is not counted. The page's frames a second while the run goes on are
counted with requestAnimationFrame. Side by side in the same process: identify's layout with
nothing logged (the page's own floor); the view before (a row per sample and entity, every
estimated arm kept in the 3D view); `identify.view.IdentifyView` alone (its live stream: the
force, l_h1 and l_h2 and one row of path and arm a flush); and what `identify --view serve`
sends: IdentifyView with session.rrd's `SessionView` in the same recording (the dummy's joints,
counts, skeleton and true arm, the robot's TCP and the grasp path at 100 Hz, sent at each of the
capture's flushes; to the live view only the last true arm of each flush, as identify does).

    python tests/bench/live_view_bench.py            # 60 s, the issue's case
    python tests/bench/live_view_bench.py --seconds 10   # quick
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path
from tempfile import TemporaryDirectory

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from dummyarm import params as hw
from dummyarm.capture.live import LiveViewer
from dummyarm.capture.state import CaptureConfig
from dummyarm.capture.view import SessionView, open_recording
from dummyarm.estimate.synthetic import PathSpec, synthetic_path
from dummyarm.identify.online import OnlineFit
from dummyarm.identify.view import IdentifyView

from tests.support import chromium

RATE_HZ = 100.0
MARKER = (255, 0, 255)
WAIT_S = 600.0
BOX = rr.Boxes3D(half_sizes=[[300, 300, 300]], colors=[MARKER], fill_mode="solid")


def _samples(seconds: float) -> list[tuple]:
    """(t_s, x_mm, z_mm, snapshot or None, psi_rad, q1_rad, q2_rad) at RATE_HZ."""
    path, truth = synthetic_path(PathSpec(n_points=int(seconds * RATE_HZ), rate_hz=RATE_HZ))
    fit = OnlineFit()
    out = []
    for i, (t, x, z, psi) in enumerate(zip(path.t_s, path.x_mm, path.z_mm, path.psi_rad, strict=True)):
        snap = fit.update(float(t), float(x), float(z), float(psi))
        out.append((float(t), float(x), float(z), snap, float(psi), truth.q1_rad[i], truth.q2_rad[i]))
    return out


class Before:
    """The live view as it was: a row per sample and entity, the arms' whole history drawn."""

    def __init__(self, live: LiveViewer) -> None:
        history = rrb.VisibleTimeRange(
            "lift", start=rrb.TimeRangeBoundary.infinite(), end=rrb.TimeRangeBoundary.cursor_relative()
        )
        layout = rrb.Blueprint(
            rrb.Horizontal(
                rrb.Spatial3DView(origin="/s", time_ranges=history),
                rrb.TimeSeriesView(origin="/estimate"),
            )
        )
        self.rec = open_recording(None, live, layout)
        self.points: list = []

    def sample(self, t_s: float, x: float, z: float, snap: object, *_truth: float) -> None:
        self.rec.set_time("lift", duration=t_s)
        self.points.append((x, 0.0, z))
        if len(self.points) >= 50:
            self.rec.log("s/path", rr.LineStrips3D([self.points]))
            self.points = self.points[-1:]
        if snap is not None:
            arm = [(p[0], 0.0, p[1]) for p in (snap.shoulder_xz_mm, snap.elbow_xz_mm, snap.grasp_xz_mm)]
            self.rec.log("s/arm", rr.LineStrips3D([arm]))
            self.rec.log("estimate/l1_mm", rr.Scalars(snap.l1_mm))
            self.rec.log("estimate/l2_mm", rr.Scalars(snap.l2_mm))

    def marker(self) -> None:
        self.rec.log("s/marker", BOX)
        self.rec.flush()


class After:
    """identify's view now, alone."""

    def __init__(self, live: LiveViewer) -> None:
        self.view = IdentifyView(None, live, 40.0)

    def sample(self, t_s: float, x: float, z: float, snap: object, *_truth: float) -> None:
        if snap is not None:
            self.view.estimate(snap, None, 5.0)  # type: ignore[arg-type]
        self.view.sample(t_s, self.view.t0_host_ns + int(t_s * 1e9), x, z, 20.0, "lifting", None)

    def marker(self) -> None:
        self.view.flush()
        self.rec.log("s/marker", BOX)
        self.rec.flush()

    @property
    def rec(self) -> rr.RecordingStream:
        assert self.view.live_rec is not None
        return self.view.live_rec


class Nothing(After):
    """identify's layout with nothing logged: how far behind the page is by itself (its frames
    and the screenshot that sees the marker)."""

    def sample(self, t_s: float, *_: object) -> None:
        self._t_s = t_s

    def marker(self) -> None:
        # at the run's last time, as the others' (not at the start marker's time, where the
        # viewer's time cursor never moved on)
        for timeline in ("time", "lift"):
            self.rec.set_time(timeline, duration=self._t_s)
        super().marker()


class Identify(After):
    """What `identify --view serve` sends: identify's view and session.rrd's in one recording."""

    def __init__(self, live: LiveViewer) -> None:
        super().__init__(live)
        self.params = hw.load()
        shared = self.view.shared()
        self.session = SessionView(
            None, self.params, shared.recording_id, live, shared.blueprint, shared.live_entities
        )
        self.session.start_at(shared.t0_host_ns)
        names = [j.name for j in self.params.joints]
        self._q1, self._q2 = names.index("shoulder_flexion"), names.index("elbow_flexion")
        self._flush_s = CaptureConfig.flush_period_s
        self._next_flush_s = self._flush_s

    def sample(self, t_s: float, x: float, z: float, snap: object, *truth: float) -> None:
        super().sample(t_s, x, z, snap)
        psi, q1, q2 = truth
        t_ns = self.view.t0_host_ns + int(t_s * 1e9)
        angles = np.zeros(len(self.params.joints))
        angles[self._q1], angles[self._q2] = q1, q2
        self.session.dummy(t_ns, angles, np.zeros(len(angles), np.int64))
        self.session.robot(t_ns, np.array([0.5 + x * 1e-3, 0.0, 0.3 + z * 1e-3]))
        self.session.grasp([t_ns], np.array([x]), np.array([z]), np.array([psi]))
        if t_s >= self._next_flush_s:  # the capture flushes every flush_period_s
            self.session.flush()
            self._next_flush_s += self._flush_s

    def marker(self) -> None:
        self.session.close()  # the session's last rows sent, as at the end of a capture
        super().marker()


def _magenta(rgb: np.ndarray) -> int:
    """Pixels of the marker's hue, whatever the 3D view's shading made of its brightness."""
    r, g, b = (rgb[..., k].astype(int) for k in range(3))
    return int(((r > 170) & (b > 170) & (g < 50) & (abs(r - b) < 40)).sum())  # not l_h2 (150, 40, 170)


# counts the frames the page draws: the viewer asks for each with requestAnimationFrame
COUNT_FRAMES = """(() => {
  const ask = window.requestAnimationFrame.bind(window);
  window.__frames = 0;
  window.requestAnimationFrame = (draw) => ask((t) => { window.__frames++; draw(t); });
})();"""


def _run(kind: type, samples: list[tuple], shot: Path, keep: Path | None = None) -> dict[str, float]:
    """Seconds of logging, seconds from the end until the marker is drawn (inf: not within
    WAIT_S), the frames a second the page drew while the run went on, and how long one
    screenshot of the page takes once it is still (what the lag's measure itself costs)."""
    urls: list[str] = []
    live = LiveViewer("serve", announce=urls.append)
    view = kind(live)
    url = urls[0].split()[2]
    out = {"logged_s": 0.0, "lag_s": float("inf"), "fps": 0.0, "shot_s": 0.0}
    with chromium.Browser() as browser:
        browser.call("Page.addScriptToEvaluateOnNewDocument", source=COUNT_FRAMES)
        browser.open(url)
        # the page's own start (its wasm, on a loaded machine minutes) is not the lag measured:
        # the run begins once the page draws a marker, which is then cleared
        for timeline in ("time", "lift"):
            view.rec.set_time(timeline, duration=0.0)
        view.rec.log("s/marker", BOX)
        view.rec.flush()
        if not _seen(browser, shot):
            return out
        view.rec.log("s/marker", rr.Clear(recursive=False))
        frames = float(browser.text("String(window.__frames)"))
        start = time.monotonic()
        for i, (t, x, z, snap, *truth) in enumerate(samples):
            ahead = start + i / RATE_HZ - time.monotonic()
            if ahead > 0:
                time.sleep(ahead)
            view.sample(t, x, z, snap, *truth)
        out["logged_s"] = time.monotonic() - start
        out["fps"] = (float(browser.text("String(window.__frames)")) - frames) / out["logged_s"]
        if keep is not None:  # the view as the run ends, before the marker covers it
            time.sleep(20.0)
            browser.screenshot(keep)
        view.marker()
        end = time.monotonic()
        if _seen(browser, shot):
            out["lag_s"] = time.monotonic() - end
            start = time.monotonic()
            for _ in range(3):
                browser.screenshot(shot)
            out["shot_s"] = (time.monotonic() - start) / 3
    return out


def _seen(browser: chromium.Browser, shot: Path) -> bool:
    """Waits (at most WAIT_S) until the marker is drawn."""
    start = time.monotonic()
    while time.monotonic() - start < WAIT_S:
        if _magenta(browser.screenshot(shot)) > 2000:
            return True
        time.sleep(0.2)
    return False


# each row opens its own served viewer in its own Chromium (the page's start is most of a row's time)
KINDS: dict[str, tuple[str, type]] = {
    "nothing": ("nothing logged (the page's own floor)", Nothing),
    "before": ("before: a row per sample, arms' history", Before),
    "after": ("IdentifyView alone", After),
    "identify": ("identify --view serve: IdentifyView + SessionView", Identify),
}


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--seconds", type=float, default=60.0, help="length of the identify (default: 60)")
    parser.add_argument("--screenshot", type=Path, help="keep IdentifyView's page at the end here (PNG)")
    parser.add_argument(
        "--rows",
        nargs="+",
        choices=sorted(KINDS),
        default=list(KINDS),
        help="which rows to run (default: all; the suite's smallest size runs the two whose logging "
        "the others share: before and identify)",
    )
    args = parser.parse_args()
    samples = _samples(args.seconds)
    load = os.getloadavg()[0]
    print(f"{len(samples)} samples, {args.seconds:g} s at {RATE_HZ:g} Hz; Chromium headless, SwiftShader")
    print(f"load average (1 min) at the start: {load:.1f} on {os.cpu_count()} cores")
    columns = ("logged in (s)", "viewer behind at the end (s)", "page's frames/s", "one screenshot (s)")
    print(f"| logging | {' | '.join(columns)} | load at the end |")
    print("|---|---|---|---|---|---|")
    with TemporaryDirectory() as tmp:
        for name, kind in (KINDS[row] for row in KINDS if row in args.rows):
            keep = args.screenshot if kind is Identify else None
            r = _run(kind, samples, Path(tmp) / "shot.png", keep)
            print(
                f"| {name} | {r['logged_s']:.1f} | {r['lag_s']:.2f} | {r['fps']:.1f} | {r['shot_s']:.2f} "
                f"| {os.getloadavg()[0]:.1f} |",
                flush=True,
            )


if __name__ == "__main__":
    main()
