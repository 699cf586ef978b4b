"""The live view as a lab user meets it: `identify --twin --view serve` prints an address that
answers while it runs, and Debian's headless Chromium (software GL) opening it renders the
recording, not a blank page or an error: rerun's viewer with the dummy's true arm, the grasp
force and its limit, the estimated arm and l_h2 drawn in their colours (counted in screenshots). The page is
watched until each has been drawn; the estimate and l_h2 come later in the lift, and a software-
rendered page on a loaded machine ingests slowly, so the watch is a wait, never a time bound."""

from __future__ import annotations

import os
import pty
import signal
import socket
import subprocess
import sys
import threading
import time
import urllib.parse
import urllib.request
from pathlib import Path

import pytest
from dummyarm.capture.live import LiveViewer, viewer_executable
from dummyarm.capture.view import TRUE_ARM_COLOR
from dummyarm.errors import DummyarmError
from dummyarm.identify import blueprint as bp
from dummyarm.identify.status import length_text

from tests.support import chromium
from tests.support.waits import EVENT_WAIT_S

RENDER_WAIT_S = 600.0  # wasm start-up and software GL on a loaded 2-core machine; a wait, not a bound
# what counts as drawn: an arm (3D view) by its pixels, a line a few pixels wide over tens of
# pixels; a series (plots) by the pixel columns it spans, which its legend's dot alone does not
MIN_PIXELS, MIN_COLUMNS = 40, 40
ARMS = {"dummy's true arm": TRUE_ARM_COLOR, "estimated arm": bp.ARM_COLOR}
SERIES = {"grasp force": bp.FORCE_COLOR, "force limit": bp.LIMIT_COLOR, "l_h2": bp.L2_COLOR}


def _drawn(rgb) -> dict[str, bool]:
    arms = {name: chromium.pixels_near(rgb, c) >= MIN_PIXELS for name, c in ARMS.items()}
    return arms | {name: chromium.columns_near(rgb, c) >= MIN_COLUMNS for name, c in SERIES.items()}


def _watch(url: str, shot: Path) -> dict[str, bool]:
    """Screenshots every few seconds until each of ARMS and SERIES has been drawn or the wait is
    over (the page keeps what it received when the run, and so the server, ends). Returns which
    were drawn; `shot` keeps the screenshot that showed the most of them at once."""
    seen = dict.fromkeys(ARMS | SERIES, False)
    best = -1
    frame = shot.with_suffix(".last.png")
    with chromium.Browser() as browser:
        browser.open(url)
        deadline = time.monotonic() + RENDER_WAIT_S
        while time.monotonic() < deadline and not all(seen.values()):
            time.sleep(5.0)
            drawn = _drawn(browser.screenshot(frame))
            seen = {name: seen[name] or now for name, now in drawn.items()}
            if sum(drawn.values()) >= best:
                best = sum(drawn.values())
                frame.replace(shot)
        seen["page title is the viewer"] = browser.text("document.title") == "Rerun Viewer"
    return seen


@pytest.mark.slow
def test_identify_view_serve_prints_an_address_whose_page_renders_the_recording(tmp_path):
    """Run from a terminal (a pty), as a lab user does. The relay goes with the recording that
    hosts it, and the page would then say "Data source failed" at the end of a run that went
    well: identify keeps the page's server once the session is saved, says so, and closes it on
    Ctrl-C with status 0."""
    out = tmp_path / "s"
    terminal, stdin = pty.openpty()
    cmd = [sys.executable, "-m", "dummyarm.cli", "identify", "--twin", "--out", str(out)]
    proc = subprocess.Popen(
        [*cmd, "--speed-fraction", "0.1", "--view", "serve"],
        stdin=stdin,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    os.close(stdin)
    lines: list[str] = []
    threading.Thread(target=lambda: lines.extend(proc.stderr), daemon=True).start()

    def line(prefix: str) -> str | None:
        deadline = time.monotonic() + RENDER_WAIT_S
        while time.monotonic() < deadline and proc.poll() is None:
            found = [x for x in lines if x.startswith(prefix)]
            if found:
                return found[0]
            time.sleep(0.2)
        return None

    try:
        first = line("live view: http")
        assert first is not None, "no address: " + "".join(lines)
        url = first.split()[2]
        assert url.startswith("http://127.0.0.1:")
        page = urllib.request.urlopen(url, timeout=EVENT_WAIT_S).read().decode()
        assert "<html" in page.lower()
        shot = tmp_path / "live_view.png"
        seen = _watch(url, shot)
        held = line("live view: still at ")
        assert held is not None, "".join(lines[-20:])
        assert "Ctrl-C closes it" in held and str(out) in held and (out / "identify.json").is_file()
        relay = urllib.parse.urlparse(urllib.parse.parse_qs(urllib.parse.urlparse(url).query)["url"][0])
        socket.create_connection((relay.hostname, relay.port), timeout=EVENT_WAIT_S).close()
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=EVENT_WAIT_S) == 0, "".join(lines[-20:])
        assert not any("Traceback" in x for x in lines), "".join(lines)
        with pytest.raises(OSError):  # the relay has gone with the command
            socket.create_connection((relay.hostname, relay.port), timeout=EVENT_WAIT_S).close()
    finally:
        os.close(terminal)
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    # the session's two recordings are one (same application and recording id): else the page
    # shows identify's alone, without the dummy's true arm
    ids = [_store_id(out / name) for name in ("identify.rrd", "session.rrd")]
    assert ids[0] == ids[1] and ids[0][0] == "dummyarm"
    assert seen.pop("page title is the viewer")
    assert all(seen.values()), f"not drawn: {seen} (screenshot {shot})"


def test_only_a_served_view_in_a_terminal_is_held_at_the_end(monkeypatch):
    """Run from a script (stdin not a terminal) or with the native viewer, nothing waits."""
    with open(os.devnull) as null:
        monkeypatch.setattr(sys, "stdin", null)
        assert not LiveViewer("serve").holds and not LiveViewer("serve").keep(object())
    terminal, other = pty.openpty()
    try:
        with os.fdopen(other) as tty:
            monkeypatch.setattr(sys, "stdin", tty)
            assert LiveViewer("serve").holds
            if viewer_executable() is not None:
                assert not LiveViewer("spawn").holds
    finally:
        os.close(terminal)


def _store_id(path: Path) -> tuple[str, str]:
    rerun = Path(sys.executable).parent / "rerun"
    text = subprocess.run(
        [str(rerun), "rrd", "print", str(path)], capture_output=True, text=True, timeout=300
    ).stdout
    start = text.index("StoreId(")
    fields = [f.strip().strip('",') for f in text[start:].split("\n")[1:4]]
    assert fields[0] == "Recording"
    return fields[1], fields[2]


def test_spawn_finds_the_viewer_beside_the_interpreter_with_the_venv_not_activated():
    env = {k: v for k, v in os.environ.items() if k not in ("VIRTUAL_ENV",)}
    env["PATH"] = "/usr/bin:/bin"  # as a shell that never activated the venv
    found = subprocess.run(
        [sys.executable, "-c", "from dummyarm.capture.live import viewer_executable as v; print(v())"],
        capture_output=True,
        text=True,
        env=env,
        check=True,
    ).stdout.strip()
    assert found == str(Path(sys.executable).parent / "rerun") and Path(found).is_file()


def test_spawn_without_a_viewer_is_one_line_saying_what_to_do(monkeypatch, tmp_path):
    monkeypatch.setattr(sys, "executable", str(tmp_path / "python"))
    monkeypatch.setenv("PATH", str(tmp_path))
    assert viewer_executable() is None
    with pytest.raises(DummyarmError) as e:
        LiveViewer("spawn")
    message = str(e.value)
    assert "\n" not in message and "--view serve" in message and "install rerun-sdk" in message


def _venv_without_the_viewer(root: Path) -> Path:
    """A venv sharing this one's packages whose bin/ has no `rerun`: a viewer binary that did not
    install, or was deleted. Returns its python."""
    here = Path(sys.prefix)
    (root / "bin").mkdir(parents=True)
    (root / "pyvenv.cfg").write_text((here / "pyvenv.cfg").read_text())
    (root / "bin" / "python").symlink_to(Path(sys.executable).resolve())
    lib = root / "lib" / f"python{sys.version_info.major}.{sys.version_info.minor}"
    lib.mkdir(parents=True)
    (lib / "site-packages").symlink_to(here / lib.relative_to(root) / "site-packages")
    return root / "bin" / "python"


def test_spawn_without_a_viewer_is_refused_before_the_session_directory_exists(tmp_path):
    python = _venv_without_the_viewer(tmp_path / "venv")
    out = tmp_path / "never"
    run = subprocess.run(
        [str(python), "-m", "dummyarm.cli", "identify", "--twin", "--out", str(out), "--view", "spawn"],
        capture_output=True,
        text=True,
        env={**os.environ, "PATH": "/usr/bin:/bin"},
        timeout=300,
    )
    assert run.returncode == 2, run.stderr
    assert run.stderr.count("\n") == 1 and "Traceback" not in run.stderr
    assert "--view serve" in run.stderr
    assert not out.exists()


def test_a_length_is_shown_with_its_interval_only_when_the_interval_says_something():
    assert length_text("l_h1", 183.0, 1775122335055180.8, False) == "l_h1 undetermined"
    assert length_text("l_h2", float("nan"), float("inf"), False) == "l_h2 undetermined"
    assert length_text("l_h1", None, None, False) == "l_h1 undetermined"
    assert length_text("l_h1", 312.4, 42.3, False) == "l_h1 312.4 [270.1, 354.7] mm"
    # seen at Ctrl-C before the elbow lifted: a tight interval about no humerus at all
    assert length_text("l_h1", 1.1, 39.3, False) == "l_h1 undetermined"
    assert length_text("l_h1", 299.0, 4.8, True) == "l_h1 299.0 [294.2, 303.8] mm determined"
