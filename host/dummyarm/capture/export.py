"""Export a session as tables for MATLAB and pandas: CSV (exact round trip) or Parquet.

Three tables, one time zero (the grasp time that set S, else the session start); every column
name ends in its unit:

- `joints`: t_s, t_host_s, one column per joint `<name>_rad` (calibrated angles).
- `robot`: t_s, t_host_s, x_m, y_m, z_m, qw, qx, qy, qz (TCP in the robot base frame; the
  quaternion is unitless).
- `grasp_path`: t_s, x_mm, z_mm, psi_rad: the CSV `dummyarm estimate` reads.

Parquet files carry each column's unit as field metadata (`unit`) and the session's id and time
zero as schema metadata. Exports before this layout named the grasp columns t, x, z, psi and the
times t, t_host; `read_table` reads both and says what changed.
"""

from __future__ import annotations

import csv
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from dummyarm.errors import DummyarmError
from dummyarm.session.reader import Session, grasp_path_of, load

FORMATS = ("csv", "parquet")
TABLES = ("joints", "robot", "grasp_path")
# the names of exports before unit suffixes -> the names now
RENAMED = {"t": "t_s", "t_host": "t_host_s", "x": "x_mm", "z": "z_mm", "psi": "psi_rad"}
_UNITS = {"_s": "s", "_m": "m", "_mm": "mm", "_rad": "rad"}


def unit_of(column: str) -> str:
    """The unit a column's name ends in ("1" for the quaternion's unitless components)."""
    for suffix, unit in _UNITS.items():
        if column.endswith(suffix):
            return unit
    return "1"


def tables(session: Session) -> dict[str, dict[str, np.ndarray]]:
    """The session's tables as columns (name -> array)."""
    t0 = session.grasp_time_ns if session.grasp_time_ns is not None else int(session.meta["started_host_ns"])
    out: dict[str, dict[str, np.ndarray]] = {}
    if session.dummy is not None:
        d = session.dummy
        cols = {"t_s": (d.t_ns - t0) * 1e-9, "t_host_s": (d.t_host_ns - t0) * 1e-9}
        cols.update({f"{n}_rad": d.angles_rad[:, i] for i, n in enumerate(d.names)})
        out["joints"] = cols
    if session.robot is not None:
        r = session.robot
        cols = {"t_s": (r.t_ns - t0) * 1e-9, "t_host_s": (r.t_host_ns - t0) * 1e-9}
        cols.update({f"{a}_m": r.position_m[:, i] for i, a in enumerate("xyz")})
        cols.update({f"q{a}": r.quaternion_wxyz[:, i] for i, a in enumerate("wxyz")})
        out["robot"] = cols
        grasp = grasp_path_of(session)  # /grasp/pose as recorded: what estimate fits
        out["grasp_path"] = {
            "t_s": grasp.t_s,
            "x_mm": grasp.x_mm,
            "z_mm": grasp.z_mm,
            "psi_rad": grasp.psi_rad,
        }
    return out


def _write_csv(path: Path, cols: dict[str, np.ndarray], _meta: dict[str, str]) -> None:
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(cols)
        for row in zip(*cols.values(), strict=True):
            w.writerow([repr(float(v)) for v in row])  # repr: the shortest text that reads back exactly


def _write_parquet(path: Path, cols: dict[str, np.ndarray], meta: dict[str, str]) -> None:
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        raise DummyarmError("Parquet export needs pyarrow: pip install pyarrow") from None
    fields = [pa.field(k, pa.float64(), metadata={"unit": unit_of(k)}) for k in cols]
    schema = pa.schema(fields, metadata=meta)
    table = pa.table([pa.array(np.asarray(v, float)) for v in cols.values()], schema=schema)
    pq.write_table(table, path)


def export(
    path: str | Path,
    fmt: str = "csv",
    out_dir: str | Path | None = None,
    force: bool = False,
    on_progress: Callable[[str], None] | None = None,
) -> list[Path]:
    """Write the tables of session `path` into `out_dir` (default DIR/export); returns the files.

    Tables an earlier export left there are refused unless `force`; `on_progress` gets one line per
    step (reading the session, each table with its rows and time).
    """
    if fmt not in FORMATS:
        raise DummyarmError(f"unknown export format {fmt!r}; choose {' or '.join(FORMATS)}")
    say = on_progress or (lambda _line: None)
    started = time.monotonic()
    session_path = Path(path)
    target = Path(out_dir) if out_dir is not None else session_path / "export"
    existing = [target / f"{name}.{fmt}" for name in TABLES if (target / f"{name}.{fmt}").exists()]
    if existing and not force:
        raise DummyarmError(
            f"{target} already holds {', '.join(p.name for p in existing)} from an earlier export; "
            "pass --force to overwrite, or choose another --out"
        )
    say(f"reading {session_path} ...")
    session = load(session_path)
    say(f"read the session in {time.monotonic() - started:.1f} s; building the tables ...")
    all_tables = tables(session)
    try:
        target.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise DummyarmError(f"cannot create {target}: {e.strerror}") from None
    writer = _write_csv if fmt == "csv" else _write_parquet
    t0 = session.grasp_time_ns if session.grasp_time_ns is not None else session.meta["started_host_ns"]
    meta = {"session_id": str(session.meta.get("session_id", "")), "time_zero_host_ns": str(t0)}
    written = []
    for name, cols in all_tables.items():
        final = target / f"{name}.{fmt}"
        tmp = final.with_name(final.name + ".part")
        rows = len(next(iter(cols.values())))
        step = time.monotonic()
        try:
            writer(tmp, cols, meta)
            tmp.replace(final)  # never a half-written table under the final name
        except OSError as e:
            tmp.unlink(missing_ok=True)
            raise DummyarmError(f"cannot write {final}: {e.strerror}") from None
        say(f"wrote {final.name}: {rows} rows in {time.monotonic() - step:.1f} s")
        written.append(final)
    say(f"export done in {time.monotonic() - started:.1f} s")
    return written


def read_table(path: str | Path, on_note: Callable[[str], None] | None = None) -> dict[str, np.ndarray]:
    """An exported table (CSV or Parquet) as columns, in today's names; an older export's bare
    names (t, x, z, psi, t_host) are renamed, and `on_note` is told so once."""
    p = Path(path)
    if p.suffix == ".parquet":
        import pyarrow.parquet as pq

        table = pq.read_table(p)
        cols = {name: table.column(name).to_numpy() for name in table.column_names}
    else:
        try:
            data = np.genfromtxt(p, delimiter=",", names=True, dtype=float, encoding="utf-8")
        except (OSError, ValueError) as e:
            raise DummyarmError(f"cannot read {p}: {e}") from None
        cols = {name: np.atleast_1d(data[name]) for name in data.dtype.names}
    old = [c for c in cols if c in RENAMED]
    if old and on_note is not None:
        on_note(
            f"{p.name} is an older export: columns {', '.join(old)} are now "
            f"{', '.join(RENAMED[c] for c in old)} (same values; the unit is in the name)"
        )
    return {RENAMED.get(c, c): v for c, v in cols.items()}
