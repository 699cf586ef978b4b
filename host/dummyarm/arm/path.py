"""The grasp point's path in the sagittal plane S (mm, rad): what capture records and estimate fits.

Conventions shared with the twin and capture: x horizontal, pointing from the shoulder along the
resting arm, z up. psi is the gripper's (= the forearm's) angle in S, so the elbow lies at
(x, z) - l_h2 * (cos psi, sin psi) (eq. 30 with psi = q_h1 + q_h2).
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dummyarm.errors import DummyarmError

CSV_COLUMNS = ("t", "x", "z", "psi")
# `dummyarm export`'s grasp_path.csv: the same columns with their units in their names
CSV_UNIT_COLUMNS = ("t_s", "x_mm", "z_mm", "psi_rad")
CSV3D_COLUMNS = ("t", "x", "y", "z", "ux", "uy", "uz")
MIN_POINTS = 10


def columns(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """np.column_stack((a, b)) of two 1-D arrays of one length: its values, at a third of its cost."""
    out = np.empty((a.size, 2))
    out[:, 0] = a
    out[:, 1] = b
    return out


def _as_column(name: str, values: object, n: int | None) -> np.ndarray:
    a = np.asarray(values, dtype=float)
    if a.ndim != 1:
        raise DummyarmError(f"grasp path: column {name!r} must be one-dimensional, got shape {a.shape}")
    if n is not None and a.size != n:
        raise DummyarmError(f"grasp path: column {name!r} has {a.size} values, expected {n}")
    bad = np.flatnonzero(~np.isfinite(a))
    if bad.size:
        raise DummyarmError(
            f"grasp path: column {name!r} has {bad.size} NaN/inf value(s), first at sample {bad[0]}"
        )
    return a


@dataclass(frozen=True)
class GraspPath:
    """N samples of the grasp point: t_s (s), x_mm, z_mm (mm, in S), psi_rad (rad)."""

    t_s: np.ndarray
    x_mm: np.ndarray
    z_mm: np.ndarray
    psi_rad: np.ndarray
    notes: tuple[str, ...] = ()  # what reading the input changed (rows dropped), for every result
    # (N - 1,) True where the step to the next sample is a gap; None: found from t_s (`gap_mask`).
    # A decimated path carries its source's gaps: its own time steps are long wherever the robot rested.
    gaps: np.ndarray | None = None

    def __post_init__(self) -> None:
        t = _as_column("t", self.t_s, None)
        for name, attr in (("t", "t_s"), ("x", "x_mm"), ("z", "z_mm"), ("psi", "psi_rad")):
            object.__setattr__(self, attr, _as_column(name, getattr(self, attr), t.size))
        if t.size < MIN_POINTS:
            raise DummyarmError(f"grasp path: {t.size} samples, at least {MIN_POINTS} are needed")
        # The estimators and the online updates take the samples in time order.
        back = np.flatnonzero(np.diff(self.t_s) <= 0)
        if back.size:
            i = int(back[0]) + 1
            raise DummyarmError(
                f"grasp path: time does not increase at sample {i} "
                f"(t = {self.t_s[i]:g} s after {self.t_s[i - 1]:g} s); the samples must be in time order"
            )

        if self.gaps is not None:
            g = np.asarray(self.gaps, dtype=bool)
            if g.shape != (self.t_s.size - 1,):
                raise DummyarmError(f"grasp path: gaps must have shape ({self.t_s.size - 1},), got {g.shape}")
            object.__setattr__(self, "gaps", g)

    def __len__(self) -> int:
        return int(self.t_s.size)

    @property
    def gap_after(self) -> np.ndarray:
        """(N - 1,) True where the step to the next sample is a gap."""
        return gap_mask(self.t_s) if self.gaps is None else self.gaps

    @property
    def xz_mm(self) -> np.ndarray:
        """(N, 2) grasp positions."""
        return columns(self.x_mm, self.z_mm)

    @property
    def normal(self) -> np.ndarray:
        """(N, 2) unit vectors (cos psi, sin psi): from the elbow towards the grasp point."""
        return columns(np.cos(self.psi_rad), np.sin(self.psi_rad))

    def head(self, n: int) -> GraspPath:
        """The first n samples (what an online estimator has seen so far)."""
        return GraspPath(self.t_s[:n], self.x_mm[:n], self.z_mm[:n], self.psi_rad[:n])


@dataclass(frozen=True)
class GraspPath3D:
    """N samples of the grasp point in 3D (mm) with the forearm's unit axis u (elbow -> grasp)."""

    t_s: np.ndarray
    xyz_mm: np.ndarray
    forearm_axis: np.ndarray
    notes: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        t = _as_column("t", self.t_s, None)
        object.__setattr__(self, "t_s", t)
        for name, attr in (("xyz", "xyz_mm"), ("u", "forearm_axis")):
            a = np.asarray(getattr(self, attr), dtype=float)
            if a.shape != (t.size, 3):
                raise DummyarmError(f"3D grasp path: {name} must have shape ({t.size}, 3), got {a.shape}")
            if not np.isfinite(a).all():
                raise DummyarmError(f"3D grasp path: {name} has NaN/inf values")
            object.__setattr__(self, attr, a)
        norm = np.linalg.norm(self.forearm_axis, axis=1)
        if np.any(norm < 1e-9):
            raise DummyarmError("3D grasp path: the forearm axis (ux, uy, uz) has zero length")
        object.__setattr__(self, "forearm_axis", self.forearm_axis / norm[:, None])
        if t.size < MIN_POINTS:
            raise DummyarmError(f"3D grasp path: {t.size} samples, at least {MIN_POINTS} are needed")


LENGTH_UNITS_MM = {"mm": 1.0, "cm": 10.0, "m": 1000.0}
PSI_UNITS_RAD = {"rad": 1.0, "deg": np.pi / 180.0}
GAP_FACTOR = 5.0  # a step in time this many median sample intervals long is a gap ...
MIN_GAP_S = 0.05  # ... and at least this long


def _check_text(path: Path) -> list[str]:
    """The header's column names; a one-line error for a file that is not a UTF-8 text CSV."""
    try:
        with open(path, "rb") as f:
            head = f.read(1 << 16)
    except OSError as e:
        raise DummyarmError(f"cannot read {path}: {e.strerror}") from e
    try:
        text = head.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        if e.start < len(head) - 4 or b"\0" in head:  # a multi-byte character cut at the chunk's end is fine
            raise DummyarmError(f"{path} is not a text CSV file (not UTF-8)") from None
        text = head[: e.start].decode("utf-8-sig")
    if "\0" in text:
        raise DummyarmError(f"{path} is not a text CSV file (not UTF-8)")
    if not text.strip():
        raise DummyarmError(f"{path}: empty file, expected a header")
    return [h.strip() for h in text.splitlines()[0].split(",")]


def _read_columns(path: Path, columns: tuple[str, ...]) -> tuple[dict[str, np.ndarray], int]:
    """The columns as float arrays, streamed (pyarrow's CSV reader, block by block), and the rows dropped.

    Rows with an empty, NaN or infinite value in a needed column, or with too few fields (a line
    cut short when a recording stopped), are dropped and counted; text in a needed column is an
    error naming the row. Spaces around the header's names are ignored. Memory: the kept values
    plus one block.
    """
    import pyarrow as pa
    from pyarrow import csv as pacsv

    header = _check_text(path)
    missing = [c for c in columns if c not in header]
    if missing:
        raise DummyarmError(
            f"{path}: missing column(s) {', '.join(missing)}; the header must contain {','.join(columns)}"
        )
    bad_rows = 0

    def skip(_row: object) -> str:
        nonlocal bad_rows
        bad_rows += 1
        return "skip"

    chunks: dict[str, list[np.ndarray]] = {c: [] for c in columns}
    dropped = 0
    reader = batch = cols = None
    try:
        reader = pacsv.open_csv(
            path,
            # the header's names as read above (spaces after the commas stripped, as `t, x, z, psi`
            # from a hand-edited file); pyarrow itself takes the values' leading spaces. On this
            # thread: with use_threads the reader reads ahead on pyarrow's pool, and a command that
            # refuses the file right after could exit while a read task still ran (apache/arrow
            # #43604): SIGABRT, seen once under load, after the refusal had been printed
            read_options=pacsv.ReadOptions(
                block_size=1 << 22, column_names=header, skip_rows=1, use_threads=False
            ),
            parse_options=pacsv.ParseOptions(invalid_row_handler=skip),
            convert_options=pacsv.ConvertOptions(
                include_columns=list(columns), column_types={c: pa.float64() for c in columns}
            ),
        )
        for batch in reader:
            cols = [batch.column(c).to_numpy(zero_copy_only=False) for c in columns]
            ok = np.logical_and.reduce([np.isfinite(a) for a in cols])  # null -> NaN
            dropped += int(ok.size - ok.sum())
            for c, a in zip(columns, cols, strict=True):
                chunks[c].append(a[ok] if not ok.all() else a)
    except pa.ArrowInvalid as e:
        msg = str(e).splitlines()[0].replace("CSV conversion error to double: ", "")
        raise DummyarmError(f"{path}: {msg} (not a number)") from None
    except OSError as e:
        raise DummyarmError(f"cannot read {path}: {e}") from None
    data = {c: (np.concatenate(v) if v else np.zeros(0)) for c, v in chunks.items()}
    del reader, batch, cols, chunks
    pa.default_memory_pool().release_unused()  # the blocks' buffers, back to the system now
    return data, dropped + bad_rows


def _dropped_note(n: int) -> tuple[str, ...]:
    return (f"{n} row(s) with empty, NaN or missing values were dropped",) if n else ()


def read_csv(path: str | Path, psi_unit: str = "rad", length_unit: str = "mm") -> GraspPath:
    """Read a CSV with header `t,x,z,psi` (s, mm, mm, rad; other units by name), or export's
    `t_s,x_mm,z_mm,psi_rad` (units fixed by the names); other columns are ignored."""
    p = Path(path)
    if set(CSV_UNIT_COLUMNS) <= set(_check_text(p)):
        if (psi_unit, length_unit) != ("rad", "mm"):
            raise DummyarmError(f"{p}: its columns name their units (mm, rad); drop --psi-unit/--length-unit")
        d, dropped = _read_columns(p, CSV_UNIT_COLUMNS)
        d = dict(zip(CSV_COLUMNS, d.values(), strict=True))
    else:
        d, dropped = _read_columns(p, CSV_COLUMNS)
    k, a = LENGTH_UNITS_MM[length_unit], PSI_UNITS_RAD[psi_unit]
    try:
        return GraspPath(d["t"], d["x"] * k, d["z"] * k, d["psi"] * a, notes=_dropped_note(dropped))
    except DummyarmError as e:
        raise DummyarmError(f"{p}: {e}") from None


def read_csv3d(path: str | Path, length_unit: str = "mm") -> GraspPath3D:
    """Read a CSV with header `t,x,y,z,ux,uy,uz` (s, mm, unit forearm axis elbow -> grasp)."""
    p = Path(path)
    d, dropped = _read_columns(p, CSV3D_COLUMNS)
    k = LENGTH_UNITS_MM[length_unit]
    try:
        return GraspPath3D(
            d["t"],
            np.column_stack((d["x"], d["y"], d["z"])) * k,
            np.column_stack((d["ux"], d["uy"], d["uz"])),
            notes=_dropped_note(dropped),
        )
    except DummyarmError as e:
        raise DummyarmError(f"{p}: {e}") from None


def gap_mask(t_s: np.ndarray) -> np.ndarray:
    """(N - 1,) True where the step to the next sample is a gap (GAP_FACTOR x median step, >= MIN_GAP_S)."""
    dt = np.diff(np.asarray(t_s, dtype=float))
    if dt.size == 0:
        return np.zeros(0, dtype=bool)
    return dt > max(GAP_FACTOR * float(np.median(dt)), MIN_GAP_S)


def write_csv(path: str | Path, grasp: GraspPath) -> None:
    """Write a path as `t,x,z,psi` (export, the twin, tests and notebooks)."""
    p = Path(path)
    tmp = p.with_suffix(p.suffix + ".part")
    with open(tmp, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(CSV_COLUMNS)
        for row in zip(grasp.t_s, grasp.x_mm, grasp.z_mm, grasp.psi_rad, strict=True):
            w.writerow([repr(float(v)) for v in row])
    tmp.replace(p)
