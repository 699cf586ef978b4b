"""`dummyarm identify` checks its options before it opens a port: exit 2, the option named, no DIR."""

from pathlib import Path

import pytest
from dummyarm.cli import main
from dummyarm.params import load

BAD = {
    "no_dummy_on_a_bench": (["--fri", "30200", "--no-dummy"], "--no-dummy is for --twin"),
    "serial_with_twin": (["--twin", "--serial", "P"], "leave out --serial"),
    "patient_on_a_bench": (["--fri", "30200", "--active-patient", "resist:5"], "--active-patient"),
    "negative_slip": (["--twin", "--grasp-slip-mm", "-1"], "--grasp-slip-mm must be"),
    "nan_slip": (["--twin", "--grasp-slip-mm", "nan"], "--grasp-slip-mm must be"),
    "seat_turn_on_a_bench": (["--fri", "30200", "--seat-turn-deg", "30"], "use them with --twin"),
    "seat_turn_too_far": (["--twin", "--seat-turn-deg", "120"], "--seat-turn-deg must be in [-90, 90]"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_a_bad_option_is_refused_before_a_port_is_opened(tmp_path, capsys, case):
    extra, message = BAD[case]
    out = tmp_path / "session"
    assert main(["identify", "--out", str(out), *extra]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    assert not out.exists()


def test_the_twin_is_the_dummy_of_the_params_file_the_host_reads(tmp_path, capsys):
    """--params builds the twin's dummy too: a posture inside the packaged shoulder's range but
    outside the file's is refused with the file's range (the twin once read the packaged file)."""
    packaged = load()
    text = Path(packaged.source).read_text(encoding="utf-8")
    narrow = text.replace(
        'name = "shoulder_abduction"\nblock = "shoulder"\nrange_deg = [0.0, 90.0]',
        'name = "shoulder_abduction"\nblock = "shoulder"\nrange_deg = [0.0, 30.0]',
    )
    assert narrow != text
    params = tmp_path / "params.toml"
    params.write_text(narrow, encoding="utf-8")
    out = tmp_path / "session"
    args = ["identify", "--twin", "--params", str(params), "--abduction-deg", "40", "--out", str(out)]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "outside the dummy's range 0..30 deg" in err and "Traceback" not in err
    assert not out.exists()
