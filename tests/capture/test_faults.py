"""Faults during capture: SIGKILL, a file-size limit (a full disk), SIGINT/SIGTERM, a robot that
stops sending, the dummy unplugged, bytes flipped on the line, bad sessions on load."""

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from dummyarm.capture.replay import replay
from dummyarm.errors import DummyarmError
from dummyarm.session import msgs
from dummyarm.session.mcapread import read
from dummyarm.session.reader import load, load_grasp_path, load_truth
from mcap.exceptions import McapError
from mcap.reader import NonSeekingReader
from mcap_ros2.decoder import DecoderFactory

from tests.support.capture_helpers import SessionWatch, at_least, capture
from tests.support.waits import EVENT_WAIT_S

HERE = Path(__file__).parent


def start(out, *args):
    proc = subprocess.Popen(
        [sys.executable, str(HERE / "capture_proc.py"), str(out), *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert proc.stdout.readline().strip() == "capturing"
    return proc


def wait_for_meta(out, until, what):
    """The periodic meta.json, once `until(meta)` holds."""
    deadline = time.monotonic() + EVENT_WAIT_S
    while time.monotonic() < deadline:
        try:
            meta = json.loads((out / "meta.json").read_text())
            if until(meta):
                return meta
        except (FileNotFoundError, json.JSONDecodeError):
            pass
        time.sleep(0.05)
    raise AssertionError(f"the capture never got {what}")


def recorded(meta, kind):
    return meta["counts"].get(f"{kind}_samples", 0)


def test_sigkill_keeps_every_sample_of_the_last_meta_period_but_one_and_the_file_stays_readable(tmp_path):
    out = tmp_path / "killed"
    proc = start(out, "record")
    # Samples are flushed every 0.5 s and meta.json written every 1 s, after the flush of its
    # turn: by the time the next meta.json is out, every sample the previous one counted has
    # been flushed. Counted so, the claim holds however slowly a loaded machine runs.
    counted = wait_for_meta(out, lambda m: recorded(m, "dummy") >= 100, "100 joint states")
    wait_for_meta(out, lambda m: m["duration_s"] > counted["duration_s"], "a second meta.json")
    proc.kill()
    proc.wait(timeout=EVENT_WAIT_S)
    # mcap's own reader streams every flushed chunk, then reports the missing footer.
    log_times = []
    with open(out / "session.mcap", "rb") as f:
        reader = NonSeekingReader(f, decoder_factories=[DecoderFactory()])
        with pytest.raises(McapError):
            for _, channel, message, _ in reader.iter_decoded_messages(log_time_order=False):
                if channel.topic == msgs.JOINTS_TOPIC:
                    log_times.append(message.log_time)
    assert len(log_times) >= recorded(counted, "dummy") >= 100
    session = load(out)  # meta.json (periodic) says it did not end cleanly, so the cut is expected
    assert not session.complete and not session.meta["ended_cleanly"]
    assert session.dummy.t_ns.size == len(log_times)
    report = replay(out, tmp_path / "r.rrd")
    assert report.ok, report.mismatches


def test_a_file_size_limit_stops_cleanly_and_keeps_what_was_written(tmp_path):
    out = tmp_path / "full"
    proc = start(out, "record", "60000")  # the limit: 60 kB more once 50 joint states are flushed
    stdout, stderr = proc.communicate(timeout=EVENT_WAIT_S)
    assert proc.returncode == 3, stderr
    assert "writing the session failed" in stderr and "is kept" in stderr
    meta = json.loads((out / "meta.json").read_text())
    assert not meta["ended_cleanly"] and "File too large" in meta["problems"][0]
    limit, flushed = (int(v) for v in stdout.split("limit ")[1].split()[:2])
    assert (out / "session.mcap").stat().st_size <= limit
    session = load(out)
    assert session.dummy.t_ns.size >= flushed >= 50 and session.robot.t_ns.size > 0


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_sigint_and_sigterm_finalise_the_session(tmp_path, signum):
    out = tmp_path / "stopped"
    proc = start(out, "cli")
    counted = wait_for_meta(out, lambda m: recorded(m, "robot") >= 200, "200 robot poses")
    proc.send_signal(signum)
    stdout, stderr = proc.communicate(timeout=EVENT_WAIT_S)
    assert proc.returncode == 0, stderr
    assert "ended cleanly" in stdout
    session = load(out)
    assert session.complete and session.meta["ended_cleanly"]
    assert session.robot.t_ns.size >= recorded(counted, "robot")


def test_a_robot_that_stops_sending_is_reported_and_the_dummy_goes_on(tmp_path):
    out, stopped_at = tmp_path / "s", []

    def stop_robot(bench):
        watch = SessionWatch(out)
        watch.wait(at_least(dummy_samples=30, robot_samples=100), "its first samples")
        bench.controller.stop()
        # meta.json is written once a second: the first count written after the stop is at least
        # the count at the stop (one read before it may be a second old, 100 samples short)
        before = watch.counts()["dummy_samples"]
        after = watch.wait(lambda c: c.get("dummy_samples", 0) > before, "a meta.json after the stop")
        stopped_at.append(after["dummy_samples"])

    def until(c):  # the robot reported silent, and the dummy 100 samples on since it stopped
        silent = c.get("silences_robot", 0) >= 1
        return stopped_at and silent and c.get("dummy_samples", 0) >= stopped_at[0] + 100

    result = capture(out, "fri", until, during=stop_robot, silence_s=0.3)
    meta = result.meta
    assert result.ended_cleanly
    assert meta["counts"]["silences_robot"] >= 1
    assert any("robot: nothing received" in e for e in meta["events"])
    session = load(out)  # the dummy kept streaming after the robot went quiet
    assert np.sum(session.dummy.t_host_ns > session.robot.t_host_ns.max()) >= 100


def test_the_dummy_unplugged_mid_session_is_reported_and_recovered(tmp_path):
    out, emulated, replugged_at = tmp_path / "u", [], []

    def unplug(bench):
        emulated.append(bench.emulated_dummy)
        SessionWatch(out).wait(at_least(dummy_samples=50), "its first samples")
        bench.emulated_dummy.unplug()
        # out until the capture has said so: its silence watch runs at each flush, and a fixed
        # pause could end between two of them
        SessionWatch(out).wait(lambda c: c.get("silences_dummy", 0) >= 1, "the dummy's silence")
        bench.emulated_dummy.replug()
        replugged_at.append(SessionWatch(out).counts().get("dummy_samples", 0))

    def until(c):  # the link back, and 50 samples on since the replug
        return replugged_at and c.get("dummy_samples", 0) >= replugged_at[0] + 50

    result = capture(out, "fri", until, during=unplug, silence_s=0.3)
    meta = result.meta
    assert result.ended_cleanly
    assert meta["dummy"]["stats"]["disconnects"] >= 1
    assert meta["counts"]["silences_dummy"] >= 1
    assert any("dummy: delivering again" in e for e in meta["events"])
    stats = meta["dummy"]["stats"]
    # A plain unplug: every sample the device took while the cable was out is counted from the
    # seq gap, and no restart is invented; the session has a hole where the cable was out, at
    # least the 0.3 s of silence the capture needed to say so (how many samples that is depends on
    # how soon the watch ran: 46-60+ seen)
    assert stats["lost_samples"] == emulated[0].samples_lost_unplugged > 0
    assert stats.get("device_resets", 0) == 0 and stats.get("reconnects_unverified", 0) == 0
    t = load(tmp_path / "u").dummy.t_host_ns
    assert np.diff(t).max() > 0.3e9
    assert replay(tmp_path / "u").ok


def test_bytes_flipped_on_the_line_are_counted_and_recorded_raw(tmp_path):
    out = tmp_path / "n"

    def noise(bench):
        SessionWatch(out).wait(at_least(dummy_samples=20), "its first samples")
        for _ in range(5):
            bench.emulated_dummy.inject(b"\x05\xff\x13\x37garbage\x00")
            time.sleep(0.05)

    statuses = []

    def until(c):  # all five counted, and a status line since
        return c.get("rejected_serial", 0) >= 5 and statuses and "bad frames 5" in statuses[-1].line()

    result = capture(out, None, until, during=noise, on_status=statuses.append, status_period_s=0.1)
    assert result.meta["counts"]["rejected_serial"] == 5
    assert "bad frames 5" in statuses[-1].line()  # the live status line shows them
    report = replay(tmp_path / "n")
    assert report.ok and report.counts["serial_rejected"] == 5


def test_bad_sessions_are_rejected_with_the_problem_named(tmp_path, fri_session):
    import shutil

    with pytest.raises(DummyarmError, match="not a directory"):
        load(tmp_path / "nowhere")
    with pytest.raises(DummyarmError, match=r"needs session\.mcap and meta\.json"):
        load(tmp_path)
    out, _ = fri_session
    cut = tmp_path / "cut"
    shutil.copytree(out, cut)
    data = (cut / "session.mcap").read_bytes()
    (cut / "session.mcap").write_bytes(data[: len(data) // 2])
    with pytest.raises(DummyarmError, match=r"truncated .* ended cleanly"):
        load(cut)
    (cut / "session.mcap").write_bytes(data[:5])
    with pytest.raises(DummyarmError, match="not a readable MCAP"):
        read(cut / "session.mcap")
    (cut / "session.mcap").write_bytes(data)
    (cut / "truth.json").write_text('{"l1_mm": 300}')
    with pytest.raises(DummyarmError, match=r"truth\.json is not a valid truth file"):
        load_truth(cut)
    (cut / "meta.json").write_text("{")
    with pytest.raises(DummyarmError, match=r"meta\.json is not readable JSON"):
        load(cut)


def test_a_session_without_a_robot_has_no_grasp_path(tmp_path):
    capture(tmp_path / "d", None, at_least(dummy_samples=20))
    with pytest.raises(DummyarmError, match="no robot poses"):
        load_grasp_path(tmp_path / "d")


def test_capture_refuses_a_non_empty_directory_and_a_missing_port(tmp_path, capsys):
    from dummyarm.cli import main

    (tmp_path / "old").mkdir()
    (tmp_path / "old" / "meta.json").write_text("{}")
    assert main(["capture", "--serial", "/dev/ttyACM0", "--out", str(tmp_path / "old")]) == 2
    assert "is not empty" in capsys.readouterr().err
    assert main(["capture", "--serial", str(tmp_path / "ttyNONE"), "--out", str(tmp_path / "new")]) == 2
    assert "no such port" in capsys.readouterr().err
    assert not (tmp_path / "new").exists()  # nothing half-made


def test_capture_refuses_a_busy_port(tmp_path, capsys):
    import serial
    from dummyarm.cli import main
    from dummyarm.dummy.emulated_port import EmulatedDummy
    from dummyarm.dummy.emulator import DummyDevice, still

    with EmulatedDummy(DummyDevice(still([500.0] * 6))) as emu, serial.Serial(emu.port, exclusive=True):
        assert main(["capture", "--serial", emu.port, "--out", str(tmp_path / "s")]) == 2
    assert "busy" in capsys.readouterr().err
    assert not (tmp_path / "s").exists()
