"""Export's tables as an older script meets them: the columns renamed with their units, said once."""

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
from dummyarm.arm.path import read_csv
from dummyarm.capture.export import read_table, unit_of


def test_an_older_exports_bare_names_are_read_under_todays_names_with_a_note(tmp_path):
    old = tmp_path / "grasp_path.csv"
    old.write_text("t,x,z,psi\n0.0,1.5,2.0,0.25\n0.01,1.75,2.5,0.5\n")
    notes = []
    cols = read_table(old, notes.append)
    assert set(cols) == {"t_s", "x_mm", "z_mm", "psi_rad"}
    np.testing.assert_array_equal(cols["x_mm"], [1.5, 1.75])
    assert len(notes) == 1 and "x, z, psi" in notes[0] and "x_mm, z_mm, psi_rad" in notes[0]
    pq.write_table(pa.table({"t": [0.0], "t_host": [0.1], "x_m": [0.5]}), tmp_path / "robot.parquet")
    notes.clear()
    cols = read_table(tmp_path / "robot.parquet", notes.append)
    assert set(cols) == {"t_s", "t_host_s", "x_m"} and "t_host" in notes[0]


def test_todays_names_read_without_a_note_and_by_the_estimators(tmp_path):
    new = tmp_path / "grasp_path.csv"
    rows = "\n".join(f"{0.01 * i!r},{100.0 + i!r},{float(i)!r},{0.01 * i!r}" for i in range(20))
    new.write_text("t_s,x_mm,z_mm,psi_rad\n" + rows + "\n")
    notes = []
    assert set(read_table(new, notes.append)) == {"t_s", "x_mm", "z_mm", "psi_rad"} and notes == []
    path = read_csv(new)  # `dummyarm estimate`'s reader takes both layouts
    np.testing.assert_array_equal(path.x_mm, 100.0 + np.arange(20))
    assert [unit_of(c) for c in ("t_host_s", "x_m", "z_mm", "psi_rad", "qx")] == ["s", "m", "mm", "rad", "1"]
