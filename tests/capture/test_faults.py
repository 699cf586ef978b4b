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

from tests.support.capture_helpers import capture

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


def wait_for_meta(out, min_duration_s, timeout_s=20.0):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            meta = json.loads((out / "meta.json").read_text())
            if meta["duration_s"] >= min_duration_s:
                return meta
        except (FileNotFoundError, json.JSONDecodeError):
            pass
        time.sleep(0.05)
    raise AssertionError("the capture never got going")


def test_sigkill_loses_at_most_one_second_and_the_file_stays_readable(tmp_path):
    out = tmp_path / "killed"
    proc = start(out, "record")
    wait_for_meta(out, 2.0)
    t_kill_unix_ns = time.time_ns()
    proc.kill()
    proc.wait(timeout=10)
    # mcap's own reader streams every flushed chunk, then reports the missing footer.
    log_times = []
    with open(out / "session.mcap", "rb") as f:
        reader = NonSeekingReader(f, decoder_factories=[DecoderFactory()])
        with pytest.raises(McapError):
            for _, channel, message, _ in reader.iter_decoded_messages(log_time_order=False):
                if channel.topic == msgs.JOINTS_TOPIC:
                    log_times.append(message.log_time)
    assert len(log_times) >= 150
    assert t_kill_unix_ns - max(log_times) < 1.0e9
    session = load(out)  # meta.json (periodic) says it did not end cleanly, so the cut is expected
    assert not session.complete and not session.meta["ended_cleanly"]
    assert session.dummy.t_ns.size == len(log_times)
    assert replay(out, tmp_path / "r.rrd").ok


def test_a_file_size_limit_stops_cleanly_and_keeps_what_was_written(tmp_path):
    out = tmp_path / "full"
    limit = 120_000
    proc = start(out, "record", str(limit))
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 3, stderr
    assert "writing the session failed" in stderr and "is kept" in stderr
    meta = json.loads((out / "meta.json").read_text())
    assert not meta["ended_cleanly"] and "File too large" in meta["problems"][0]
    assert (out / "session.mcap").stat().st_size <= limit
    session = load(out)
    assert session.dummy.t_ns.size > 50 and session.robot.t_ns.size > 200


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_sigint_and_sigterm_finalise_the_session(tmp_path, signum):
    out = tmp_path / "stopped"
    proc = start(out, "cli")
    wait_for_meta(out, 1.0)
    proc.send_signal(signum)
    stdout, stderr = proc.communicate(timeout=20)
    assert proc.returncode == 0, stderr
    assert "ended cleanly" in stdout
    session = load(out)
    assert session.complete and session.meta["ended_cleanly"]
    assert session.robot.t_ns.size > 200


def test_a_robot_that_stops_sending_is_reported_and_the_dummy_goes_on(tmp_path):
    def stop_robot(bench):
        time.sleep(0.6)
        bench.controller.stop()

    result = capture(tmp_path / "s", "fri", duration_s=1.8, during=stop_robot, silence_s=0.3)
    meta = result.meta
    assert result.ended_cleanly
    assert meta["counts"]["silences_robot"] >= 1
    assert any("robot: nothing received" in e for e in meta["events"])
    assert meta["counts"]["dummy_samples"] >= 150  # the dummy kept streaming after the robot went quiet
    assert meta["last_host_ns"]["dummy"] - meta["last_host_ns"]["robot"] > 0.8e9


def test_the_dummy_unplugged_mid_session_is_reported_and_recovered(tmp_path):
    emulated = []

    def unplug(bench):
        emulated.append(bench.emulated_dummy)
        time.sleep(0.5)
        bench.emulated_dummy.unplug()
        time.sleep(0.7)
        bench.emulated_dummy.replug()

    result = capture(tmp_path / "u", "fri", duration_s=3.0, during=unplug, silence_s=0.3)
    meta = result.meta
    assert result.ended_cleanly
    assert meta["dummy"]["stats"]["disconnects"] >= 1
    assert meta["counts"]["silences_dummy"] >= 1
    assert any("dummy: delivering again" in e for e in meta["events"])
    stats = meta["dummy"]["stats"]
    # A plain unplug: every sample the device took while the cable was out is counted from the
    # seq gap, and no restart is invented; the session has a hole where the cable was out.
    assert stats["lost_samples"] == emulated[0].samples_lost_unplugged >= 60
    assert stats.get("device_resets", 0) == 0 and stats.get("reconnects_unverified", 0) == 0
    t = load(tmp_path / "u").dummy.t_host_ns
    assert np.diff(t).max() > 0.5e9
    assert replay(tmp_path / "u").ok


def test_bytes_flipped_on_the_line_are_counted_and_recorded_raw(tmp_path):
    def noise(bench):
        time.sleep(0.4)
        for _ in range(5):
            bench.emulated_dummy.inject(b"\x05\xff\x13\x37garbage\x00")
            time.sleep(0.05)

    statuses = []
    result = capture(tmp_path / "n", None, duration_s=1.2, during=noise, on_status=statuses.append)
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
    capture(tmp_path / "d", None, duration_s=0.5)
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
