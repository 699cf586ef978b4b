"""Counts -> joint angles: per joint `angle_rad = gain * counts10 + offset` (docs/calibration.md).

`counts10` is the ADC value scaled to 10 bits, so one table serves every oversampling setting.
A calibration comes from a versioned TOML file per device id, from the table in the device's
EEPROM (a CAL frame), or, by default, from the original firmware's two-point constants in
params.toml (the original dummy's, docs/sources.md).
"""

from __future__ import annotations

import dataclasses
import math
import os
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import tomli_w

from dummyarm import params as hw
from dummyarm.dummy.protocol import Cal
from dummyarm.dummy.protocol.plausible import MAX_COUNTS
from dummyarm.errors import DummyarmError

FORMAT = 1
UNSET_DEVICE_ID = 0xFFFFFFFF
# What a joint's line can be. Its pot is read straight through the 10-bit converter, so the full
# scale (1023 counts) spans the pot's electrical travel: 300 deg (hardware/params.toml); the
# nominal table's joints span 254-290 deg. A pot of another travel, or a joint geared 2:1 either
# way, stays inside these bounds; a table outside them describes no dummy (a damaged or foreign
# EEPROM table, degrees stored as radians: a full scale of 260 rad).
FULL_SCALE_COUNTS10 = 1023
MIN_FULL_SCALE_RAD = math.radians(90.0)
MAX_FULL_SCALE_RAD = math.radians(720.0)
MAX_ANGLE_RAD = math.radians(360.0)  # of any count 0..1023: a joint turns less than a turn either way


def counts10(adc: Sequence[int] | np.ndarray, adc_bits: int) -> np.ndarray:
    """An ADC value of `adc_bits` (10, 11 or 12: x1, x4, x16 oversampling) as 10-bit counts, the
    table's unit. Other widths are ones the firmware never sends (`dummyarm.dummy.protocol.plausible`:
    the links refuse such samples before they get here)."""
    if adc_bits not in MAX_COUNTS:
        raise ValueError(f"adc_bits {adc_bits} is not one the firmware sends")
    return np.asarray(adc, dtype=float) / (1 << (adc_bits - 10))


@dataclass(frozen=True)
class JointCalibration:
    name: str
    gain_rad_per_count: float  # per 10-bit count
    offset_rad: float
    # The points a multi-point fit used (empty for the nominal or an EEPROM table).
    points_counts: tuple[float, ...] = ()
    points_deg: tuple[float, ...] = ()

    def residuals_deg(self) -> np.ndarray:
        c, a = np.asarray(self.points_counts), np.asarray(self.points_deg)
        return np.degrees(self.gain_rad_per_count * c + self.offset_rad) - a


@dataclass(frozen=True)
class Calibration:
    joints: tuple[JointCalibration, ...]
    source: str  # "nominal", "eeprom" or the file it was read from
    device_id: int | None = None
    created: str | None = None
    notes: dict[str, str] = field(default_factory=dict)
    # Sources passed over on the way to this one, and why (an EEPROM table outside the bounds).
    refused: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if len(self.joints) != 6:
            raise DummyarmError(f"a calibration has 6 joints, {self.source} has {len(self.joints)}")
        for j in self.joints:
            problem = physical_problem(j.gain_rad_per_count, j.offset_rad)
            if problem is not None:
                raise DummyarmError(f"{self.source}: joint {j.name} {problem}")

    @property
    def gains(self) -> np.ndarray:
        return np.array([j.gain_rad_per_count for j in self.joints])

    @property
    def offsets(self) -> np.ndarray:
        return np.array([j.offset_rad for j in self.joints])

    def angles_rad(self, adc: Sequence[int] | np.ndarray, adc_bits: int = 10) -> np.ndarray:
        """Joint angles (rad) of one sample's counts, or of an (N, 6) array of them."""
        return counts10(adc, adc_bits) * self.gains + self.offsets

    def table(self) -> tuple[tuple[float, float], ...]:
        """The (gain, offset) pairs WRITE_CAL stores in the EEPROM."""
        return tuple((j.gain_rad_per_count, j.offset_rad) for j in self.joints)

    def replace_joint(self, joint: JointCalibration) -> Calibration:
        joints = tuple(joint if j.name == joint.name else j for j in self.joints)
        return Calibration(joints, self.source, self.device_id, self.created, dict(self.notes), self.refused)


def physical_problem(gain_rad_per_count: object, offset_rad: object) -> str | None:
    """Why a joint's (gain, offset) cannot be a dummy's calibration (the bounds above), or None."""
    if not all(
        isinstance(v, (int, float)) and not isinstance(v, bool) for v in (gain_rad_per_count, offset_rad)
    ):
        return f"has gain {gain_rad_per_count!r} and offset {offset_rad!r}; both must be numbers"
    gain, offset = float(gain_rad_per_count), float(offset_rad)  # type: ignore[arg-type]
    if not (math.isfinite(gain) and math.isfinite(offset)):
        return f"has a gain of {gain:g} rad/count and an offset of {offset:g} rad; both must be finite"
    span = abs(gain) * FULL_SCALE_COUNTS10
    if not MIN_FULL_SCALE_RAD <= span <= MAX_FULL_SCALE_RAD:
        return (
            f"has a gain of {gain:.6g} rad/count: 0..{FULL_SCALE_COUNTS10} counts would span "
            f"{math.degrees(span):.4g} deg, where a pot read straight spans "
            f"{math.degrees(MIN_FULL_SCALE_RAD):.0f}-{math.degrees(MAX_FULL_SCALE_RAD):.0f} deg"
        )
    worst = max(abs(offset), abs(offset + gain * FULL_SCALE_COUNTS10))
    if worst > MAX_ANGLE_RAD:
        return (
            f"has an offset of {offset:.6g} rad: its counts would read up to {math.degrees(worst):.4g} deg, "
            f"more than a turn"
        )
    return None


def nominal(params: hw.HardwareParams | None = None) -> Calibration:
    """The original firmware's two-point constants: the documented starting default."""
    p = params or hw.load()
    joints = tuple(
        JointCalibration(
            j.name,
            j.nominal_gain_rad_per_count,
            j.nominal_offset_rad,
            tuple(map(float, j.cal_counts)),
            j.cal_deg,
        )
        for j in p.joints
    )
    return Calibration(joints, "nominal")


def from_eeprom(
    cal: Cal, device_id: int | None = None, params: hw.HardwareParams | None = None
) -> Calibration:
    """The table a CAL frame carries; DummyarmError when the device holds none."""
    if cal.valid != 1 or cal.format != 1:
        raise DummyarmError("the dummy's EEPROM holds no valid calibration table")
    names = [j.name for j in (params or hw.load()).joints]
    joints = tuple(JointCalibration(n, g, o) for n, (g, o) in zip(names, cal.table, strict=True))
    for j in joints:
        problem = physical_problem(j.gain_rad_per_count, j.offset_rad)
        if problem is not None:
            raise DummyarmError(
                f"the dummy's EEPROM table is outside physical bounds: joint {j.name} {problem}"
            )
    return Calibration(joints, "eeprom", device_id)


def fit_joint(name: str, counts10: Sequence[float], angles_deg: Sequence[float]) -> JointCalibration:
    """Least-squares gain and offset through (counts, angle) points, at least two distinct."""
    c = np.asarray(counts10, dtype=float)
    a = np.radians(np.asarray(angles_deg, dtype=float))
    if len(c) < 2 or np.ptp(c) < 1.0:
        raise DummyarmError(
            f"{name}: need at least two points whose counts differ (got {len(c)}); is the sensor connected?"
        )
    design = np.column_stack([c, np.ones_like(c)])
    (gain, offset), *_ = np.linalg.lstsq(design, a, rcond=None)
    return JointCalibration(
        name, float(gain), float(offset), tuple(map(float, c)), tuple(map(float, angles_deg))
    )


# ---- files ----


def default_path(device_id: int) -> Path:
    """~/.config/dummyarm/calibration/<device_id>.toml (XDG_CONFIG_HOME respected)."""
    base = Path(os.environ.get("XDG_CONFIG_HOME") or Path.home() / ".config")
    return base / "dummyarm" / "calibration" / f"{device_id}.toml"


def save(cal: Calibration, path: str | os.PathLike[str]) -> Path:
    """Write the file atomically: a crash leaves the old file or the new one, never half."""
    p = Path(path)
    doc = {
        "format": FORMAT,
        "device_id": cal.device_id if cal.device_id is not None else UNSET_DEVICE_ID,
        "created": cal.created or datetime.now(UTC).isoformat(timespec="seconds"),
        "model": "angle_rad = gain_rad_per_count * counts10 + offset_rad",
        **({"notes": cal.notes} if cal.notes else {}),
        "joints": [
            {
                "name": j.name,
                "gain_rad_per_count": j.gain_rad_per_count,
                "offset_rad": j.offset_rad,
                **(
                    {"points_counts": list(j.points_counts), "points_deg": list(j.points_deg)}
                    if j.points_counts
                    else {}
                ),
            }
            for j in cal.joints
        ],
    }
    tmp = p.with_name(p.name + ".tmp")
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
        with tmp.open("wb") as f:
            tomli_w.dump(doc, f)
            f.flush()
            os.fsync(f.fileno())
        tmp.replace(p)
    except OSError as e:
        tmp.unlink(missing_ok=True)
        raise DummyarmError(f"could not write the calibration file {p}: {e.strerror or e}") from None
    return p


def load(path: str | os.PathLike[str], params: hw.HardwareParams | None = None) -> Calibration:
    p = Path(path)
    try:
        doc = tomllib.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise DummyarmError(f"calibration file not found: {p}") from None
    except (OSError, UnicodeDecodeError) as e:
        raise DummyarmError(f"cannot read the calibration file {p}: {e}") from None
    except tomllib.TOMLDecodeError as e:
        raise DummyarmError(f"{p} is not valid TOML: {e}") from None
    if doc.get("format") != FORMAT:
        raise DummyarmError(f"{p}: calibration format {doc.get('format')!r}, this dummyarm reads {FORMAT}")
    names = [j.name for j in (params or hw.load()).joints]
    try:
        joints = tuple(
            JointCalibration(
                str(j["name"]),
                float(j["gain_rad_per_count"]),
                float(j["offset_rad"]),
                tuple(float(x) for x in j.get("points_counts", ())),
                tuple(float(x) for x in j.get("points_deg", ())),
            )
            for j in doc["joints"]
        )
        device_id = int(doc.get("device_id", UNSET_DEVICE_ID))
    except (KeyError, TypeError, ValueError) as e:
        raise DummyarmError(f"{p}: malformed calibration entry ({e})") from None
    if [j.name for j in joints] != names:
        raise DummyarmError(f"{p}: joints {[j.name for j in joints]} do not match the dummy's {names}")
    return Calibration(joints, str(p), device_id, doc.get("created"), dict(doc.get("notes", {})))


def resolve(
    device_id: int | None = None,
    path: str | os.PathLike[str] | None = None,
    eeprom: Cal | None = None,
    params: hw.HardwareParams | None = None,
) -> Calibration:
    """The calibration to use: a file given, else this device's file, else its EEPROM table,
    else the nominal constants.

    A file that cannot be used is an error (the user named it or wrote it); an EEPROM table that
    cannot be (another format, outside physical bounds) is passed over for the nominal constants,
    and the result's `refused` says why.
    """
    if path is not None:
        return load(path, params)
    if device_id is not None and device_id != UNSET_DEVICE_ID and default_path(device_id).exists():
        return load(default_path(device_id), params)
    if eeprom is not None and eeprom.valid == 1:
        try:
            return from_eeprom(eeprom, device_id, params)
        except DummyarmError as e:
            return dataclasses.replace(nominal(params), refused=(f"{e}; the nominal constants were applied",))
    return nominal(params)
