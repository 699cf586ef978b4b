"""`dummyarm decode FILE` through the real command-line entry point."""

from __future__ import annotations

import json

from dummyarm.cli import main
from dummyarm.dummy import protocol as p


def sample(seq: int, adc0: int = 100) -> bytes:
    return p.encode(p.Sample(seq * 10_000, (adc0, 2, 3, 4, 5, 6), 10, 0), seq)


def test_samples_and_other_frames_as_json_lines(tmp_path, capsys):
    info = p.Info(1, 1, 0, 0, 0, 23, 100, 10000, 1, 1, 500000, (6, 4, 5, 0, 2, 1), 1)
    path = tmp_path / "capture.bin"
    path.write_bytes(b"\x13\x37\x00" + p.encode(info, 0) + sample(0) + sample(1) + p.encode(p.Pong(5, 9), 4))
    assert main(["decode", str(path)]) == 0
    out, err = capsys.readouterr()
    lines = [json.loads(line) for line in out.splitlines()]
    assert [line["type"] for line in lines] == ["INFO", "SAMPLE", "SAMPLE", "PONG"]
    assert lines[1] == {
        "type": "SAMPLE",
        "seq": 0,
        "t_us": 0,
        "adc": [100, 2, 3, 4, 5, 6],
        "adc_bits": 10,
        "flags": 0,
    }
    assert lines[0]["device_id"] == 23 and lines[0]["pins"] == [6, 4, 5, 0, 2, 1]
    assert "1 rejected" in err  # the fragment before the first delimiter


def test_crc_failures_and_gaps_go_to_stderr_never_stdout(tmp_path, capsys):
    bad = bytearray(sample(2, adc0=999))
    bad[6] ^= 0x01  # inside the adc values: still valid COBS, CRC fails
    path = tmp_path / "capture.bin"
    path.write_bytes(sample(0) + sample(1) + bytes(bad) + sample(3) + sample(7))
    assert main(["decode", str(path)]) == 0
    out, err = capsys.readouterr()
    seqs = [json.loads(line)["seq"] for line in out.splitlines()]
    assert seqs == [0, 1, 3, 7]
    assert all(json.loads(line)["adc"][0] == 100 for line in out.splitlines())
    assert "BAD_CRC 1" in err
    assert "2 seq gaps (4 samples lost)" in err  # seq 2 (the corrupted one) and 4..6


def test_samples_the_firmware_cannot_send_are_flagged(tmp_path, capsys):
    odd = p.encode(p.Sample(10_000, (65535, 2, 3, 4, 5, 6), 10, 0), 1) + p.encode(
        p.Sample(20_000, (1, 2, 3, 4, 5, 6), 9, 0), 2
    )
    path = tmp_path / "capture.bin"
    path.write_bytes(sample(0) + odd + sample(3))
    assert main(["decode", str(path)]) == 0
    out, err = capsys.readouterr()
    flagged = [json.loads(line).get("impossible") for line in out.splitlines()]
    assert flagged == [None, "impossible_counts", "impossible_adc_bits", None]
    assert "frame #2: a SAMPLE the firmware cannot send (a count above" in err
    assert "2 samples the firmware cannot send" in err


def test_missing_file_is_a_clear_message_and_exit_2(tmp_path, capsys):
    assert main(["decode", str(tmp_path / "nope.bin")]) == 2
    _, err = capsys.readouterr()
    assert "cannot read" in err and "nope.bin" in err and "Traceback" not in err


def test_directory_is_a_clear_message_and_exit_2(tmp_path, capsys):
    assert main(["decode", str(tmp_path)]) == 2
    assert "cannot read" in capsys.readouterr().err
