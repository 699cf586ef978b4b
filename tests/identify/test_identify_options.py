"""`dummyarm identify` checks its options before it opens a port: exit 2, the option named, no DIR."""

import pytest
from dummyarm.cli import main

BAD = {
    "no_dummy_on_a_bench": (["--fri", "30200", "--no-dummy"], "--no-dummy is for --twin"),
    "serial_with_twin": (["--twin", "--serial", "P"], "leave out --serial"),
    "patient_on_a_bench": (["--fri", "30200", "--active-patient", "resist:5"], "--active-patient"),
    "negative_slip": (["--twin", "--grasp-slip-mm", "-1"], "--grasp-slip-mm must be"),
    "nan_slip": (["--twin", "--grasp-slip-mm", "nan"], "--grasp-slip-mm must be"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_a_bad_option_is_refused_before_a_port_is_opened(tmp_path, capsys, case):
    extra, message = BAD[case]
    out = tmp_path / "session"
    assert main(["identify", "--out", str(out), *extra]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    assert not out.exists()
