"""Export a session as tables for MATLAB and pandas: CSV (exact round trip) or Parquet.

Three tables, one time zero (the grasp time that set S, else the session start), t in s:

- `joints`: t, t_host, one column per joint `<name>_rad` (calibrated angles).
- `robot`: t, t_host, x_m, y_m, z_m, qw, qx, qy, qz (TCP in the robot base frame).
- `grasp_path`: t, x, z, psi (s, mm, mm, rad): exactly the CSV `dummyarm estimate` reads.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from dummyarm.errors import DummyarmError
from dummyarm.session.reader import Session, grasp_path_of, load

FORMATS = ("csv", "parquet")


def tables(session: Session) -> dict[str, dict[str, np.ndarray]]:
    """The session's tables as columns (name -> array)."""
    t0 = session.grasp_time_ns if session.grasp_time_ns is not None else int(session.meta["started_host_ns"])
    out: dict[str, dict[str, np.ndarray]] = {}
    if session.dummy is not None:
        d = session.dummy
        cols = {"t": (d.t_ns - t0) * 1e-9, "t_host": (d.t_host_ns - t0) * 1e-9}
        cols.update({f"{n}_rad": d.angles_rad[:, i] for i, n in enumerate(d.names)})
        out["joints"] = cols
    if session.robot is not None:
        r = session.robot
        cols = {"t": (r.t_ns - t0) * 1e-9, "t_host": (r.t_host_ns - t0) * 1e-9}
        cols.update({f"{a}_m": r.position_m[:, i] for i, a in enumerate("xyz")})
        cols.update({f"q{a}": r.quaternion_wxyz[:, i] for i, a in enumerate("wxyz")})
        out["robot"] = cols
        grasp = grasp_path_of(session)  # /grasp/pose as recorded: what estimate fits
        out["grasp_path"] = {"t": grasp.t_s, "x": grasp.x_mm, "z": grasp.z_mm, "psi": grasp.psi_rad}
    return out


def _write_csv(path: Path, cols: dict[str, np.ndarray]) -> None:
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(cols)
        for row in zip(*cols.values(), strict=True):
            w.writerow([repr(float(v)) for v in row])  # repr: the shortest text that reads back exactly


def _write_parquet(path: Path, cols: dict[str, np.ndarray]) -> None:
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        raise DummyarmError("Parquet export needs pyarrow: pip install pyarrow") from None
    pq.write_table(pa.table({k: pa.array(np.asarray(v, float)) for k, v in cols.items()}), path)


def export(path: str | Path, fmt: str = "csv", out_dir: str | Path | None = None) -> list[Path]:
    """Write the tables of session `path` into `out_dir` (default DIR/export); returns the files."""
    if fmt not in FORMATS:
        raise DummyarmError(f"unknown export format {fmt!r}; choose {' or '.join(FORMATS)}")
    session = load(path)
    target = Path(out_dir) if out_dir is not None else session.path / "export"
    try:
        target.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise DummyarmError(f"cannot create {target}: {e.strerror}") from None
    writer = _write_csv if fmt == "csv" else _write_parquet
    written = []
    for name, cols in tables(session).items():
        final = target / f"{name}.{fmt}"
        tmp = final.with_name(final.name + ".part")
        try:
            writer(tmp, cols)
            tmp.replace(final)  # never a half-written table under the final name
        except OSError as e:
            tmp.unlink(missing_ok=True)
            raise DummyarmError(f"cannot write {final}: {e.strerror}") from None
        written.append(final)
    return written
