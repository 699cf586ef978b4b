"""Which calibration a capture applies (`dummyarm.dummy.calibration.resolve`), and its record in meta.json.

meta.json keeps the table itself, not only where it came from, so replay converts counts exactly
as the capture did even after the device's file or EEPROM changed.
"""

from __future__ import annotations

from typing import Any

from dummyarm.dummy import calibration
from dummyarm.dummy.link import DummyLink
from dummyarm.errors import DummyarmError
from dummyarm.params import HardwareParams


def for_link(link: DummyLink, params: HardwareParams, path: str | None = None) -> calibration.Calibration:
    """A file given, else the device's own file, else its EEPROM table, else the nominal constants."""
    device_id = link.info.device_id if link.info is not None else None
    eeprom = None
    if path is None and link.supports_stored_calibration:
        try:
            eeprom = link.read_calibration()
        except DummyarmError:
            eeprom = None  # an older firmware or a busy line: fall back to file or nominal
    return calibration.resolve(device_id, path, eeprom, params)


def to_json(cal: calibration.Calibration) -> dict[str, Any]:
    return {
        "source": cal.source,
        "device_id": cal.device_id,
        "names": [j.name for j in cal.joints],
        "gain_rad_per_count": cal.gains.tolist(),
        "offset_rad": cal.offsets.tolist(),
        "refused": list(cal.refused),
    }


def from_json(doc: dict[str, Any]) -> calibration.Calibration:
    """The table meta.json keeps; DummyarmError naming what is wrong with it."""
    try:
        joints = tuple(
            calibration.JointCalibration(n, g, o)
            for n, g, o in zip(doc["names"], doc["gain_rad_per_count"], doc["offset_rad"], strict=True)
        )
        return calibration.Calibration(joints, str(doc["source"]), doc.get("device_id"))
    except DummyarmError as e:
        raise DummyarmError(f"meta.json's dummy.calibration cannot be applied: {e}") from None
    except (KeyError, TypeError, ValueError) as e:
        raise DummyarmError(f"meta.json's dummy.calibration is malformed ({type(e).__name__}: {e})") from None
