"""`dummyarm estimate` run as a lab runs it, on files whose units or header are not as expected.

Each mistake is one line on stderr naming the fix and exit code 2, never a traceback (issue #20).
"""

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest
from dummyarm.arm.path import write_csv
from dummyarm.estimate.path import PATH_SPAN_MAX_MM, SEGMENT_MAX_MM, TURN_RADIUS_MIN_MM
from dummyarm.estimate.synthetic import PathSpec, synthetic_path, synthetic_path_3d
from dummyarm.params import load

DUMMYARM = str(Path(__file__).resolve().parents[2] / ".venv" / "bin" / "dummyarm")


def _estimate(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([DUMMYARM, "estimate", *args], capture_output=True, text=True, timeout=300)


def _refused(proc: subprocess.CompletedProcess, message: str) -> None:
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr and proc.stdout == ""
    assert proc.stderr.count("\n") == 1 and message in proc.stderr, proc.stderr


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("units")
    write_csv(d / "p2.csv", synthetic_path(PathSpec(lift_end_deg=35.0), seed=3)[0])
    p3, _ = synthetic_path_3d(PathSpec(lift_end_deg=40.0), seed=4)
    header = "t,x,y,z,ux,uy,uz"
    cols = np.column_stack((p3.t_s, p3.xyz_mm, p3.forearm_axis))
    np.savetxt(d / "p3.csv", cols, delimiter=",", header=header, comments="")
    cols[:, 1:4] /= 1000.0
    np.savetxt(d / "p3_m.csv", cols, delimiter=",", header=header, comments="")
    rows = (d / "p2.csv").read_text().splitlines()
    (d / "spaced.csv").write_text("".join(", ".join(r.split(",")) + "\n" for r in rows))
    return d


def test_the_plausible_lengths_hold_the_dummys_and_a_persons_arm():
    hw = load()
    assert hw.l1_range_mm[1] <= SEGMENT_MAX_MM and hw.l2_range_mm[1] <= SEGMENT_MAX_MM
    # the longest path the dummy makes (both reaches, end to end) is well inside the limit
    assert 2 * (hw.l1_range_mm[1] + hw.l2_range_mm[1]) < PATH_SPAN_MAX_MM
    # the least extent per radian of turn (a half turn about the elbow, along one axis)
    assert 2 * hw.l2_range_mm[0] / (np.pi * np.sqrt(3)) > 2 * TURN_RADIUS_MIN_MM


def test_a_header_with_spaces_after_the_commas_is_read_as_without(files):
    assert (files / "spaced.csv").read_text().startswith("t, x, z, psi\n")
    out = []
    for name in ("p2.csv", "spaced.csv"):
        proc = _estimate(str(files / name), "--method", "fit", "--json")
        assert proc.returncode == 0, proc.stderr
        out.append(json.loads(proc.stdout)[0])
    assert out[0]["n_samples"] == out[1]["n_samples"] == 300
    assert out[0]["l1_mm"] == out[1]["l1_mm"] and out[0]["l2_mm"] == out[1]["l2_mm"]


@pytest.mark.parametrize(
    ("name", "unit", "method"),
    [("p2.csv", "m", "fit"), ("p2.csv", "m", "all"), ("p3.csv", "m", "fit3d"), ("p2.csv", "cm", "fit3d")],
)
def test_mm_data_given_a_larger_unit_says_to_drop_the_option(files, name, unit, method):
    proc = _estimate(str(files / name), "--length-unit", unit, "--method", method)
    _refused(proc, f"more than an arm can reach (1.8 m): are the lengths in mm? drop --length-unit {unit}")
    assert "the path spans " in proc.stderr


def test_a_3d_file_in_metres_without_the_option_is_refused_and_read_with_it(files):
    _refused(_estimate(str(files / "p3_m.csv")), "it looks like metres; pass --length-unit m")
    good = _estimate(str(files / "p3.csv"), "--json")
    metres = _estimate(str(files / "p3_m.csv"), "--length-unit", "m", "--json")
    assert good.returncode == metres.returncode == 0
    a, b = json.loads(good.stdout)[0], json.loads(metres.stdout)[0]
    assert abs(a["l2_mm"] - b["l2_mm"]) < 1e-6 and abs(b["l2_mm"] - 200.0) < 2.0
