"""`dummyarm capture` checks its options before it opens a port: exit 2, the option named, no DIR."""

import pytest
from dummyarm.cli import main

BAD = {
    "fri_port_text": (["--fri", "abc"], "--fri takes [HOST:]PORT"),
    "fri_port_range": (["--fri", "99999"], "PORT 1..65535"),
    "fri_port_zero": (["--fri", "127.0.0.1:0"], "PORT 1..65535"),
    "tcp_two_numbers": (["--fri", "30200", "--tcp", "1,2"], "--tcp must be three numbers"),
    "tcp_with_can": (["--can", "virtual:bench", "--tcp", "0,0,150"], "--tcp applies to FRI"),
    "forearm_axis_zero": (["--forearm-axis", "0,0,0"], "--forearm-axis must be a nonzero direction"),
    "forearm_axis_nan": (["--forearm-axis", "nan,0,1"], "--forearm-axis must be a nonzero direction"),
    "forearm_axis_text": (["--forearm-axis", "x,y,z"], "--forearm-axis must be three numbers"),
    "calibration_missing": (["--calibration", "no-such-calibration.toml"], "calibration file not found"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_a_bad_option_is_refused_before_the_serial_port_is_opened(tmp_path, capsys, case):
    extra, message = BAD[case]
    out = tmp_path / "session"
    # the port does not exist: reaching it would report "cannot open", not the option
    argv = ["capture", "--serial", str(tmp_path / "no-such-port"), "--out", str(out), *extra]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and "cannot open" not in err
    assert not out.exists()


@pytest.mark.parametrize("where", ["a_folder", "a_missing_folder"])
def test_replay_to_a_path_it_cannot_write_is_a_clear_error(fri_session, tmp_path, capsys, where):
    out, _ = fri_session
    rrd = tmp_path if where == "a_folder" else tmp_path / "no-such-folder" / "r.rrd"
    assert main(["replay", str(out), "--out", str(rrd)]) == 2
    assert f"cannot write the recording {rrd}" in capsys.readouterr().err


NUMBERS = {  # every numeric option of every command: finite and in range, refused at parsing
    "capture_duration_inf": (
        ["capture", "--serial", "P", "--out", "{out}", "--duration", "inf"],
        "--duration",
    ),
    "capture_duration_nan": (
        ["capture", "--serial", "P", "--out", "{out}", "--duration", "nan"],
        "--duration",
    ),
    "capture_duration_zero": (
        ["capture", "--serial", "P", "--out", "{out}", "--duration", "0"],
        "--duration",
    ),
    "capture_rate_below_firmware": (
        ["capture", "--serial", "P", "--out", "{out}", "--rate-hz", "9"],
        "--rate-hz",
    ),
    "capture_rate_above_firmware": (
        ["capture", "--serial", "P", "--out", "{out}", "--rate-hz", "1001"],
        "--rate-hz",
    ),
    "twin_rate_fraction": (["twin", "run", "--out", "{out}", "--rate-hz", "99.5"], "--rate-hz"),
    "twin_l1_nan": (["twin", "run", "--out", "{out}", "--l1", "nan"], "--l1"),
    "twin_period_zero": (["twin", "run", "--out", "{out}", "--fri-period-ms", "0"], "--fri-period-ms"),
    "twin_backlash_negative": (["twin", "run", "--out", "{out}", "--backlash-deg", "-1"], "--backlash-deg"),
    "reproduce_workers_zero": (["reproduce", "--out", "{out}", "--workers", "0"], "--workers"),
    "reproduce_seed_fraction": (["reproduce", "--out", "{out}", "--seed", "1.5"], "--seed"),
    "calibrate_seconds_inf": (["calibrate", "--serial", "P", "--seconds", "inf"], "--seconds"),
    "calibrate_points_one": (["calibrate", "--serial", "P", "--points", "1"], "--points"),
}


@pytest.mark.parametrize("case", sorted(NUMBERS))
def test_a_number_that_is_not_finite_or_in_range_is_refused_before_anything_is_made(tmp_path, capsys, case):
    argv, option = NUMBERS[case]
    out = tmp_path / "session"
    with pytest.raises(SystemExit) as exit_:
        main([a.replace("{out}", str(out)) for a in argv])
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert f"argument {option}: must be" in err and "Traceback" not in err
    assert not out.exists()
